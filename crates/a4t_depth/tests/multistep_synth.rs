//! a4t's multi-step reconstruction against the ClearGrasp-style one-step baseline on a few
//! small scenes of the generator (`a4t_synth`, in memory), with oracle affordances,
//! normals and boundaries: the direction of the targets (issue #3, section 6) —
//! a4t's contain-region RMSE at most half the baseline's, and no worse on wrap-grasp and
//! support. The metrics are `a4t_eval`'s (per image, then averaged over images).

use a4t_core::ImageSize;
use a4t_depth::Method;
use a4t_depth::SceneEvidence;
use a4t_depth::evidence::boundary_weight_from_labels;
use a4t_depth::multistep::MultistepParams;
use a4t_eval::depth::{DepthAccumulator, DepthRegion};
use a4t_synth::{SynthConfig, generate_scene};

#[test]
fn test_a4t_beats_cleargrasp_style_on_generated_scenes() {
    let mut cfg = SynthConfig::default();
    cfg.image.width = 320;
    cfg.image.height = 180;
    cfg.output.write_preview = false;
    let params = MultistepParams::default();
    let (mut acc_cg, mut acc_a4t) = (DepthAccumulator::new(), DepthAccumulator::new());
    for index in 0..6 {
        let s = generate_scene(&cfg, 11, index).sample;
        assert_eq!(s.raw_depth.size(), ImageSize::new(320, 180));
        let w = boundary_weight_from_labels(&s.boundary);
        let ev = SceneEvidence::oracle(&s, Some(&w));
        let cg = Method::ClearGrasp.run(&ev, &params).unwrap();
        let a4t = Method::A4t.run(&ev, &params).unwrap();
        assert!(a4t.as_slice().iter().all(|d| d.is_finite()));
        // Affordance ids are 0 off the instances: the evaluated pixels are the objects'.
        let labels = &s.affordance;
        acc_cg.add_image(&cg, &s.gt_depth, labels).unwrap();
        acc_a4t.add_image(&a4t, &s.gt_depth, labels).unwrap();
    }
    let rmse = |acc: &DepthAccumulator, r| acc.mean(r).map(|m| m.rmse_m).unwrap();
    let (cg_c, a4t_c) = (
        rmse(&acc_cg, DepthRegion::Contain),
        rmse(&acc_a4t, DepthRegion::Contain),
    );
    let (cg_w, a4t_w) = (
        rmse(&acc_cg, DepthRegion::WrapGrasp),
        rmse(&acc_a4t, DepthRegion::WrapGrasp),
    );
    let (cg_s, a4t_s) = (
        rmse(&acc_cg, DepthRegion::Support),
        rmse(&acc_a4t, DepthRegion::Support),
    );
    eprintln!(
        "RMSE ClearGrasp-style → a4t: contain {cg_c:.4} → {a4t_c:.4}, wrap-grasp {cg_w:.4} → {a4t_w:.4}, support {cg_s:.4} → {a4t_s:.4}"
    );
    // The targets. Over seeds 1–8 of this test at 320x180 the contain ratio was
    // 0.01–0.21, wrap-grasp 0.2–0.6 and support 0.07–0.8 of the baseline's RMSE.
    assert!(a4t_c <= 0.5 * cg_c, "contain: a4t {a4t_c} vs {cg_c}");
    assert!(a4t_w <= cg_w, "wrap-grasp: a4t {a4t_w} vs {cg_w}");
    assert!(a4t_s <= cg_s, "support: a4t {a4t_s} vs {cg_s}");
}

/// The generator's sensor reads most glass pixels through the glass, centimetres behind
/// the surface and never in front (DESIGN.md "Details worth knowing"). With the objects'
/// raw readings observed in every step, as the pipeline observes them with predicted
/// evidence, the front envelope of `RawLocalFilter` must take a4t's objects nearer the
/// truth than the readings as read, both in RMSE and in the mean signed error.
#[test]
fn test_front_envelope_takes_the_readings_through_the_glass_forward() {
    use a4t_depth::multistep::{RawLocalFilter, RawReadings};
    let mut cfg = SynthConfig::default();
    cfg.image.width = 640;
    cfg.image.height = 360;
    cfg.output.write_preview = false;
    let with = |front_envelope: bool| MultistepParams {
        raw_readings: Some(RawReadings::EveryStep),
        raw_local: RawLocalFilter {
            front_envelope,
            ..RawLocalFilter::default()
        },
        ..MultistepParams::default()
    };
    let (mut acc_read, mut acc_env) = (DepthAccumulator::new(), DepthAccumulator::new());
    let (mut signed_read, mut signed_env, mut n) = (0.0f64, 0.0f64, 0usize);
    for index in 0..4 {
        let s = generate_scene(&cfg, 11, index).sample;
        let w = boundary_weight_from_labels(&s.boundary);
        let ev = SceneEvidence::oracle(&s, Some(&w));
        let read = Method::A4t.run(&ev, &with(false)).unwrap();
        let env = Method::A4t.run(&ev, &with(true)).unwrap();
        acc_read
            .add_image(&read, &s.gt_depth, &s.affordance)
            .unwrap();
        acc_env.add_image(&env, &s.gt_depth, &s.affordance).unwrap();
        for p in 0..s.gt_depth.as_slice().len() {
            let g = s.gt_depth.as_slice()[p] as f64;
            if s.affordance.as_slice()[p] == 0 || g <= 0.0 {
                continue;
            }
            signed_read += read.as_slice()[p] as f64 - g;
            signed_env += env.as_slice()[p] as f64 - g;
            n += 1;
        }
    }
    let rmse = |acc: &DepthAccumulator| acc.mean(DepthRegion::All).map(|m| m.rmse_m).unwrap();
    let (rmse_read, rmse_env) = (rmse(&acc_read), rmse(&acc_env));
    let (signed_read, signed_env) = (signed_read / n as f64, signed_env / n as f64);
    eprintln!(
        "objects' RMSE as read {rmse_read:.4} → envelope {rmse_env:.4} m; mean signed error {signed_read:.4} → {signed_env:.4} m"
    );
    // Measured: RMSE 0.0183 → 0.0099 m, mean signed error +8.0 → −1.3 mm. The readings as
    // read are behind on average (the mixed returns the drop keeps); the envelope must cut
    // that bias by more than 40 % without overshooting as far in front, and lower the RMSE.
    assert!(
        signed_read > 0.003,
        "as read: mean signed error {signed_read}"
    );
    assert!(
        signed_env.abs() < 0.6 * signed_read,
        "envelope: {signed_env} vs {signed_read}"
    );
    assert!(
        rmse_env < 0.9 * rmse_read,
        "RMSE envelope {rmse_env} vs as read {rmse_read}"
    );
}
