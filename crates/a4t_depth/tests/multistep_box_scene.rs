//! The multi-step reconstruction on an analytic scene: an open box-shaped container
//! (rectangular cup, real wall and base thickness) standing on a table, seen from a camera
//! 45° above the table, ray-cast exactly here. The labels follow DESIGN.md / ClearGrasp:
//! contain = inner surfaces seen through the opening, wrap-grasp = outer wall and rim top,
//! support = the outer wall's lowest band; occlusion boundary = depth jump between
//! 4-neighbours over 1 cm; contact edge = the object mask's edge elsewhere.
//!
//! The ground truth is independent of the method (exact ray casting), so the checks below
//! can fail: a4t's contain region must be much better than the ClearGrasp-style one-step
//! solve, and the walls no worse.

use a4t_core::pose::{cross, dot, normalize, sub};
use a4t_core::{DepthMap, ImageSize, Intrinsics, LabelMap, NormalMap};
use a4t_depth::multistep::regions::StepKind;
use a4t_depth::multistep::{
    MultistepParams, ObjectEvidence, reconstruct_object, reconstruct_scene,
};
use a4t_depth::{Method, SceneEvidence};

struct Scene {
    k: Intrinsics,
    gt: DepthMap,
    raw: DepthMap,
    normals: NormalMap,
    instances: LabelMap,
    affordance: LabelMap,
    boundary: LabelMap,
}

/// Outer half-extent (x, y), height, wall and base thickness, support band, metres.
const A: f64 = 0.04;
const B: f64 = 0.035;
const H: f64 = 0.08;
const T: f64 = 0.004;
const TB: f64 = 0.006;
const SUPPORT: f64 = 0.015;
/// Turn of the box about the table normal, radians.
const YAW: f64 = 0.5;

/// Nearest camera-facing hit of the ray `c + t·dir` with the box or the table:
/// `(t, normal in table frame, affordance, is_object)`.
fn cast(c: [f64; 3], dir: [f64; 3]) -> Option<(f64, [f64; 3], u8, bool)> {
    let mut best: Option<(f64, [f64; 3], u8, bool)> = None;
    let mut consider = |t: f64, n: [f64; 3], aff: u8, obj: bool| {
        if t > 1e-9 && dot(n, dir) < 0.0 && best.is_none_or(|b| t < b.0) {
            best = Some((t, n, aff, obj));
        }
    };
    let at = |t: f64| [c[0] + t * dir[0], c[1] + t * dir[1], c[2] + t * dir[2]];
    // Horizontal planes: table (outside the footprint), rim top, inner bottom.
    if dir[2].abs() > 1e-12 {
        for (z, kind) in [(0.0, 0u8), (H, 1), (TB, 2)] {
            let t = (z - c[2]) / dir[2];
            let p = at(t);
            let in_outer = p[0].abs() <= A && p[1].abs() <= B;
            let in_inner = p[0].abs() <= A - T && p[1].abs() <= B - T;
            match kind {
                0 if !in_outer => consider(t, [0.0, 0.0, 1.0], 0, false),
                1 if in_outer && !in_inner => consider(t, [0.0, 0.0, 1.0], 2, true),
                2 if in_inner => consider(t, [0.0, 0.0, 1.0], 1, true),
                _ => {}
            }
        }
    }
    // Vertical walls: outer faces point out, inner faces point in.
    for axis in 0..2 {
        if dir[axis].abs() < 1e-12 {
            continue;
        }
        let other = 1 - axis;
        let (half, half_o) = if axis == 0 { (A, B) } else { (B, A) };
        for s in [-1.0, 1.0] {
            // Outer face at s·half, normal s·e_axis.
            let t = (s * half - c[axis]) / dir[axis];
            let p = at(t);
            if p[other].abs() <= half_o && (0.0..=H).contains(&p[2]) {
                let mut n = [0.0; 3];
                n[axis] = s;
                let aff = if p[2] < SUPPORT { 3 } else { 2 };
                consider(t, n, aff, true);
            }
            // Inner face at s·(half − T), normal −s·e_axis.
            let t = (s * (half - T) - c[axis]) / dir[axis];
            let p = at(t);
            if p[other].abs() <= half_o - T && (TB..=H).contains(&p[2]) {
                let mut n = [0.0; 3];
                n[axis] = -s;
                consider(t, n, 1, true);
            }
        }
    }
    best
}

fn box_scene(width: usize, height: usize, f: f64) -> Scene {
    let size = ImageSize::new(width, height);
    let k = Intrinsics::try_new(size, f, f, width as f64 / 2.0, height as f64 / 2.0).unwrap();
    // Camera 45° above the table, 0.5 m from the box centre, looking at it.
    let target = [0.0, 0.0, H / 2.0];
    let c = [0.0, -0.36, 0.36 + H / 2.0];
    let fwd = normalize(sub(target, c)).unwrap();
    let right = [1.0, 0.0, 0.0];
    let down = cross(fwd, right);
    let n = size.area();
    let (mut gt, mut raw, mut nrm) = (vec![0f32; n], vec![0f32; n], vec![0f32; 3 * n]);
    let (mut inst, mut aff) = (vec![0u8; n], vec![0u8; n]);
    for y in 0..height {
        for x in 0..width {
            let r = k.ray(x as f64, y as f64);
            let dir: [f64; 3] = std::array::from_fn(|i| right[i] * r[0] + down[i] * r[1] + fwd[i]);
            let p = y * width + x;
            // The box is turned by YAW about the vertical so that no wall is seen
            // exactly edge-on (the energy ignores normals with n_z = 0).
            let (sn, cs) = YAW.sin_cos();
            let to_box = |v: [f64; 3]| [cs * v[0] + sn * v[1], -sn * v[0] + cs * v[1], v[2]];
            let from_box = |v: [f64; 3]| [cs * v[0] - sn * v[1], sn * v[0] + cs * v[1], v[2]];
            if let Some((t, nb, a, obj)) = cast(to_box(c), to_box(dir)) {
                let nt = from_box(nb);
                // dir has unit forward component, so t is the camera z.
                gt[p] = t as f32;
                let nc = [dot(nt, right), dot(nt, down), dot(nt, fwd)];
                nrm[3 * p..3 * p + 3].copy_from_slice(&nc.map(|v| v as f32));
                aff[p] = a;
                inst[p] = u8::from(obj);
                // The sensor reads the table through the glass.
                raw[p] = if obj {
                    let t0 = -c[2] / dir[2];
                    if t0 > 0.0 { t0 as f32 } else { 0.0 }
                } else {
                    t as f32
                };
            }
        }
    }
    // Boundaries: occlusion where 4-neighbour depths differ by > 1 cm (both sides),
    // contact = object edge pixels that are not occlusion.
    let mut bnd = vec![0u8; n];
    for y in 0..height {
        for x in 0..width {
            let p = y * width + x;
            for (yy, xx) in [(y, x + 1), (y + 1, x)] {
                if yy < height && xx < width {
                    let q = yy * width + xx;
                    if (gt[p] - gt[q]).abs() > 0.01 && (inst[p] != 0 || inst[q] != 0) {
                        bnd[p] = 1;
                        bnd[q] = 1;
                    }
                }
            }
        }
    }
    for y in 0..height {
        for x in 0..width {
            let p = y * width + x;
            if inst[p] == 0 || bnd[p] != 0 {
                continue;
            }
            let edge = [(0i64, 1i64), (0, -1), (1, 0), (-1, 0)]
                .iter()
                .any(|(dy, dx)| {
                    let (yy, xx) = (y as i64 + dy, x as i64 + dx);
                    yy < 0
                        || xx < 0
                        || yy >= height as i64
                        || xx >= width as i64
                        || inst[yy as usize * width + xx as usize] == 0
                });
            if edge {
                bnd[p] = 2;
            }
        }
    }
    Scene {
        k,
        gt: DepthMap::try_new(size, gt).unwrap(),
        raw: DepthMap::try_new(size, raw).unwrap(),
        normals: NormalMap::try_new(size, nrm).unwrap(),
        instances: LabelMap::try_new(size, inst).unwrap(),
        affordance: LabelMap::try_new(size, aff).unwrap(),
        boundary: LabelMap::try_new(size, bnd).unwrap(),
    }
}

impl Scene {
    fn evidence(&self) -> SceneEvidence<'_> {
        SceneEvidence {
            intrinsics: &self.k,
            raw_depth: &self.raw,
            instances: &self.instances,
            affordance: &self.affordance,
            boundary: &self.boundary,
            normals: &self.normals,
            boundary_weight: None,
        }
    }

    /// RMSE over the pixels of affordance `aff` (0 = every object pixel).
    fn rmse(&self, pred: &DepthMap, aff: u8) -> f64 {
        let (mut se, mut n) = (0.0, 0usize);
        for p in 0..self.gt.as_slice().len() {
            let a = self.affordance.as_slice()[p];
            if self.instances.as_slice()[p] == 0 || (aff != 0 && a != aff) {
                continue;
            }
            let e = pred.as_slice()[p] as f64 - self.gt.as_slice()[p] as f64;
            se += e * e;
            n += 1;
        }
        (se / n.max(1) as f64).sqrt()
    }
}

#[test]
fn test_scene_has_all_three_regions() {
    let s = box_scene(160, 120, 300.0);
    let count = |a: u8| s.affordance.as_slice().iter().filter(|&&v| v == a).count();
    assert!(count(1) > 200, "contain {}", count(1));
    assert!(count(2) > 200, "wrap-grasp {}", count(2));
    assert!(count(3) > 50, "support {}", count(3));
    assert!(s.boundary.as_slice().contains(&2));
}

#[test]
fn test_order_and_trace_on_box() {
    let s = box_scene(160, 120, 300.0);
    let params = MultistepParams::default();
    let ev = ObjectEvidence::from_scene(&s.evidence(), 1, 12).unwrap();
    let trace = reconstruct_object(&ev, &params).unwrap();
    let kinds = trace.kinds();
    assert_eq!(kinds[0], StepKind::ContactSolve, "{kinds:?}");
    assert!(kinds.contains(&StepKind::RimPlane), "{kinds:?}");
    let rim = trace
        .steps
        .iter()
        .find(|st| st.kind == StepKind::RimPlane)
        .unwrap();
    assert_eq!(rim.targets, [a4t_core::labels::Affordance::Contain]);
    assert!(rim.plane_observations > 5, "{}", rim.plane_observations);
    // Every step keeps its own depth, and the depth only fills in.
    for w in trace.steps.windows(2) {
        let solved = |d: &DepthMap| d.as_slice().iter().filter(|v| **v > 0.0).count();
        assert!(solved(&w[1].depth) >= solved(&w[0].depth));
    }
    assert_eq!(trace.unsolved_px, 0);
    assert!(trace.depth.as_slice().iter().all(|d| d.is_finite()));
    // The rim plane is the box's rim: every plane point of a rim pixel lies at the
    // ray-cast depth of the rim within a few mm.
    let mut worst = 0.0f64;
    for y in 0..ev.mask.height() {
        for x in 0..ev.mask.width() {
            let o = rim.observation.get(y, x);
            if rim.solve_mask.get(y, x) != 0 && o > 0.0 {
                let g = s.gt.get(y + ev.window.y0, x + ev.window.x0) as f64;
                worst = worst.max((o as f64 - g).abs());
            }
        }
    }
    assert!(worst < 0.006, "plane depth vs truth on the rim: {worst} m");
}

#[test]
fn test_a4t_beats_one_step_on_contain() {
    let s = box_scene(160, 120, 300.0);
    let params = MultistepParams::default();
    let ev = s.evidence();
    let cg = Method::ClearGrasp.run(&ev, &params).unwrap();
    let a4t = reconstruct_scene(&ev, &params).unwrap();
    assert!(a4t.fallbacks.is_empty(), "{:?}", a4t.fallbacks);
    let (cg_c, a4t_c) = (s.rmse(&cg, 1), s.rmse(&a4t.depth, 1));
    let (cg_w, a4t_w) = (s.rmse(&cg, 2), s.rmse(&a4t.depth, 2));
    let (cg_s, a4t_s) = (s.rmse(&cg, 3), s.rmse(&a4t.depth, 3));
    eprintln!(
        "contain {cg_c:.4} -> {a4t_c:.4}, wrap {cg_w:.4} -> {a4t_w:.4}, support {cg_s:.4} -> {a4t_s:.4}"
    );
    assert!(
        a4t_c <= 0.5 * cg_c,
        "contain: a4t {a4t_c} vs ClearGrasp-style {cg_c}"
    );
    assert!(a4t_c < 0.01, "contain RMSE {a4t_c}");
    assert!(
        a4t_w <= cg_w * 1.05 + 1e-3,
        "wrap-grasp: a4t {a4t_w} vs {cg_w}"
    );
    assert!(
        a4t_s <= cg_s * 1.05 + 1e-3,
        "support: a4t {a4t_s} vs {cg_s}"
    );
    assert!(a4t.depth.as_slice().iter().all(|d| d.is_finite()));
}

#[test]
fn test_bad_input_is_an_error_or_fallback() {
    let s = box_scene(64, 48, 120.0);
    let params = MultistepParams::default();
    // An instance id that does not exist.
    let e = ObjectEvidence::from_scene(&s.evidence(), 7, 4).unwrap_err();
    assert!(e.to_string().contains("empty"), "{e}");
    // All depth missing: a clear error, never NaN.
    let none = DepthMap::filled(s.gt.size(), f32::NAN);
    let ev = SceneEvidence {
        raw_depth: &none,
        ..s.evidence()
    };
    let e = reconstruct_scene(&ev, &params).unwrap_err();
    assert!(e.to_string().contains("no depth observation"), "{e}");
    // Mismatched sizes.
    let small = LabelMap::filled(ImageSize::new(3, 3), 0);
    let ev = SceneEvidence {
        affordance: &small,
        ..s.evidence()
    };
    assert!(reconstruct_scene(&ev, &params).is_err());
    // No surrounding depth in the crop (only far-away pixels are observed): the
    // whole-frame retry still reconstructs the object without NaN.
    let mut sparse = DepthMap::filled(s.gt.size(), 0.0);
    sparse.set(0, 0, s.gt.get(0, 0));
    sparse.set(0, 63, s.gt.get(0, 63));
    let ev = SceneEvidence {
        raw_depth: &sparse,
        ..s.evidence()
    };
    let r = reconstruct_scene(&ev, &params).unwrap();
    assert!(
        r.depth
            .as_slice()
            .iter()
            .all(|d| d.is_finite() && *d >= 0.0)
    );
}

#[test]
fn test_geometric_contacts_replace_missing_contact_labels() {
    let mut s = box_scene(160, 120, 300.0);
    // The labels lose every contact edge (as a predicted boundary map nearly does).
    s.boundary = s.boundary.map(|b| [if b[0] == 2 { 1 } else { b[0] }]);
    let ev = ObjectEvidence::from_scene(&s.evidence(), 1, 12).unwrap();
    let labels_only = reconstruct_object(&ev, &MultistepParams::default()).unwrap();
    assert_ne!(labels_only.kinds()[0], StepKind::ContactSolve);
    let params = MultistepParams {
        geometric_contact_tol_m: Some(0.01),
        ..MultistepParams::default()
    };
    let geometric = reconstruct_object(&ev, &params).unwrap();
    let kinds = geometric.kinds();
    assert_eq!(kinds[0], StepKind::ContactSolve, "{kinds:?}");
    assert!(kinds.contains(&StepKind::RimPlane), "{kinds:?}");
    let mut full = s.raw.clone();
    geometric.paste_into(&mut full);
    let rmse = s.rmse(&full, 0);
    assert!(rmse < 0.01, "object RMSE {rmse} m with geometric contacts");
}

#[test]
fn test_plausibility_flags_depth_below_the_table_and_above_any_cup() {
    use a4t_depth::multistep::plausibility::{PlausibilityParams, assess};
    let s = box_scene(160, 120, 300.0);
    let ev = ObjectEvidence::from_scene(&s.evidence(), 1, 12).unwrap();
    let p = PlausibilityParams::default();
    let truth = ev.window.crop(&s.gt);
    let ok = assess(&ev, &truth, &p);
    assert!(ok.below_table + ok.too_high < 0.01, "{ok:?}");
    // 20 cm deeper: behind the table (or behind the raw reading).
    let deep = truth.map(|d| [d[0] + 0.2]);
    let bad = assess(&ev, &deep, &p);
    assert!(bad.below_table + bad.behind_raw > 0.9, "{bad:?}");
    // Next to the camera, which is 0.4 m from the table plane: higher than any cup (0.35 m).
    let near = truth.map(|d| [d[0] * 0.05]);
    let high = assess(&ev, &near, &p);
    assert!(high.too_high > 0.9, "{high:?}");
    // Missing depth is counted, not held against the result.
    let none = truth.map(|_| [0.0]);
    let missing = assess(&ev, &none, &p);
    assert_eq!(missing.missing, 1.0);
    assert_eq!(missing.violations(), 0.0);
}

/// Normals as a network predicts them on glass: each object normal turned by 35° about
/// the camera's x axis, then by a pixel-dependent 10° about its y axis.
fn predicted_like_normals(s: &Scene) -> NormalMap {
    let mut out = s.normals.clone();
    let (w, h) = (s.normals.width(), s.normals.height());
    for y in 0..h {
        for x in 0..w {
            if s.instances.get(y, x) == 0 {
                continue;
            }
            let p = 3 * (y * w + x);
            let n = &mut out.as_mut_slice()[p..p + 3];
            let (a, b) = (
                35f32.to_radians(),
                (10.0 * ((x + 2 * y) % 3) as f32 - 10.0).to_radians(),
            );
            let (sa, ca, sb, cb) = (a.sin(), a.cos(), b.sin(), b.cos());
            let (x1, y1, z1) = (n[0], ca * n[1] - sa * n[2], sa * n[1] + ca * n[2]);
            n.copy_from_slice(&[cb * x1 + sb * z1, y1, -sb * x1 + cb * z1]);
        }
    }
    out
}

#[test]
fn test_raw_readings_every_step_rescue_wrong_normals() {
    use a4t_depth::multistep::RawReadings;
    let mut s = box_scene(160, 120, 300.0);
    s.normals = predicted_like_normals(&s);
    let last_resort = MultistepParams {
        raw_readings: Some(RawReadings::LastResort),
        ..MultistepParams::default()
    };
    let every_step = MultistepParams {
        raw_readings: Some(RawReadings::EveryStep),
        ..MultistepParams::default()
    };
    // Every reading on the glass saw the table through it: the filter drops them all, so
    // the choice changes nothing.
    let a = reconstruct_scene(&s.evidence(), &last_resort).unwrap();
    let b = reconstruct_scene(&s.evidence(), &every_step).unwrap();
    assert_eq!(a.depth.as_slice(), b.depth.as_slice());
    let wrong = s.rmse(&a.depth, 0);
    // A third of the glass pixels read the true surface (1 mm noise), the rest the table.
    for (p, r) in s.raw.as_mut_slice().iter_mut().enumerate() {
        if s.instances.as_slice()[p] != 0 && p % 3 == 0 {
            *r = s.gt.as_slice()[p] + if p % 2 == 0 { 0.001 } else { -0.001 };
        }
    }
    let a = reconstruct_scene(&s.evidence(), &last_resort).unwrap();
    let b = reconstruct_scene(&s.evidence(), &every_step).unwrap();
    let (paper, raw) = (s.rmse(&a.depth, 0), s.rmse(&b.depth, 0));
    eprintln!(
        "wrong normals: {wrong:.4}; with readings: last resort {paper:.4}, every step {raw:.4}"
    );
    assert!(wrong > 0.01, "the corrupted normals should hurt: {wrong}");
    // Measured: 0.207 → 0.025 m (the wrong normals still bend the surface between
    // readings).
    assert!(raw < 0.2 * paper, "every step {raw} vs last resort {paper}");
    assert!(
        raw < 0.04,
        "object RMSE {raw} m with readings in every step"
    );
}

#[test]
fn test_readings_behind_their_neighbours_are_dropped() {
    use a4t_depth::multistep::{RawLocalFilter, RawReadings};
    let mut s = box_scene(160, 120, 300.0);
    s.normals = predicted_like_normals(&s);
    // Every third glass pixel reads the true surface; every third further one reads 6 cm
    // behind it (the background through the glass, nearer than the table).
    for (p, r) in s.raw.as_mut_slice().iter_mut().enumerate() {
        if s.instances.as_slice()[p] != 0 {
            match p % 3 {
                0 => *r = s.gt.as_slice()[p],
                1 => *r = s.gt.as_slice()[p] + 0.06,
                _ => {}
            }
        }
    }
    let with = |raw_local: RawLocalFilter| MultistepParams {
        raw_readings: Some(RawReadings::EveryStep),
        raw_local,
        ..MultistepParams::default()
    };
    // The drop alone: the front envelope would also move the readings behind forward. On
    // this scene (walls seen nearly edge-on, normals 35° off) the defaults do a little
    // worse (0.0274 m against the drop's 0.0256 m: the near depth of a window on a steep
    // wall lies in front of most of it); on the generator's scenes and the real frames
    // they do better (README "Table II on the networks' predictions").
    let drop_only = RawLocalFilter {
        front_envelope: false,
        ..RawLocalFilter::default()
    };
    let kept_all = RawLocalFilter {
        tolerance_m: f64::INFINITY,
        ..drop_only
    };
    let all = reconstruct_scene(&s.evidence(), &with(kept_all)).unwrap();
    let filtered = reconstruct_scene(&s.evidence(), &with(drop_only)).unwrap();
    let (all, filtered) = (s.rmse(&all.depth, 0), s.rmse(&filtered.depth, 0));
    eprintln!("readings behind kept: {all:.4} m; dropped: {filtered:.4} m");
    assert!(all > 0.02, "the readings behind should hurt: {all}");
    // Measured: 0.037 → 0.026 m (the rest: the corrupted normals between readings).
    assert!(filtered < 0.8 * all, "dropped {filtered} vs kept {all}");
}

#[test]
fn test_readings_behind_the_fit_are_trimmed_when_nothing_else_anchors_the_object() {
    use a4t_depth::multistep::{RawReadings, RawTrim};
    let mut s = box_scene(160, 120, 300.0);
    // No contact edge (a base hidden behind another object): every edge is an occlusion,
    // so only the object's own readings anchor it (the last-resort attempt).
    for b in s.boundary.as_mut_slice() {
        if *b == 2 {
            *b = 1;
        }
    }
    // Every third glass pixel reads the true surface; every third further one reads 2 cm
    // behind it (the far wall through the glass: near enough for the local filter to keep).
    for (p, r) in s.raw.as_mut_slice().iter_mut().enumerate() {
        if s.instances.as_slice()[p] != 0 {
            match p % 3 {
                0 => *r = s.gt.as_slice()[p],
                1 => *r = s.gt.as_slice()[p] + 0.02,
                _ => {}
            }
        }
    }
    let with = |raw_trim: Option<RawTrim>| MultistepParams {
        raw_readings: Some(RawReadings::LastResort),
        raw_trim,
        ..MultistepParams::default()
    };
    let kept = reconstruct_scene(&s.evidence(), &with(None)).unwrap();
    let trimmed = reconstruct_scene(&s.evidence(), &with(Some(RawTrim::default()))).unwrap();
    let (kept, trimmed) = (s.rmse(&kept.depth, 0), s.rmse(&trimmed.depth, 0));
    eprintln!("readings behind kept: {kept:.4} m; trimmed: {trimmed:.4} m");
    assert!(
        kept > 0.005,
        "the readings behind should pull the surface back: {kept}"
    );
    assert!(trimmed < 0.3 * kept, "trimmed {trimmed} vs kept {kept}");
    assert!(trimmed < 0.003, "object RMSE {trimmed} m after trimming");
}

/// The background past the box's silhouette is a wall 2.5 m away, a tenth of the box's
/// pixels read the glass itself, and the boundary labels are lost (a predicted boundary
/// map marks few of them): the links from the box to the wall are cut by depth alone
/// (`silhouette_extent_m`, `footprint_margin_m`), and the box keeps its depth; with only
/// labelled boundaries cut, the wall drags the box back towards it.
#[test]
fn test_links_to_a_far_background_are_cut_without_boundary_labels() {
    let mut s = box_scene(160, 120, 300.0);
    let (inst, gt) = (s.instances.as_slice(), s.gt.as_slice());
    let deepest = (0..gt.len())
        .filter(|&p| inst[p] != 0)
        .map(|p| gt[p])
        .fold(0.0f32, f32::max);
    let raw: Vec<f32> = (0..gt.len())
        .map(|p| match (inst[p] != 0, p % 10 == 0) {
            (true, true) => gt[p],
            (true, false) => s.raw.as_slice()[p],
            (false, _) if gt[p] > deepest + 0.02 => 2.5,
            (false, _) => gt[p],
        })
        .collect();
    s.raw = DepthMap::try_new(s.raw.size(), raw).unwrap();
    s.boundary = s.boundary.map(|_| [0]);
    let ev = ObjectEvidence::from_scene(&s.evidence(), 1, 12).unwrap();
    let rmse_with = |params: &MultistepParams| {
        let trace = reconstruct_object(&ev, params).unwrap();
        let mut full = s.raw.clone();
        trace.paste_into(&mut full);
        s.rmse(&full, 0)
    };
    let cut = rmse_with(&MultistepParams::default());
    let labels_only = rmse_with(&MultistepParams {
        silhouette_extent_m: None,
        footprint_margin_m: None,
        ..MultistepParams::default()
    });
    // One step (no boundary label, so no region order): a one-step solve's few centimetres
    // (measured 0.032 m) against the wall's pull (measured 1.14 m).
    assert!(cut < 0.05, "object RMSE {cut} m with the depth cut");
    assert!(
        labels_only > 5.0 * cut,
        "{labels_only} m with labelled cuts only vs {cut} m"
    );
}

#[test]
fn test_solves_without_boundary_damping_ignore_the_boundary_weight() {
    let s = box_scene(160, 120, 300.0);
    // B_p = 0.001 on a band of columns through the box: the normals there do not count.
    let size = s.gt.size();
    let band = a4t_core::Image::<f32, 1>::from_fn(size, |_, x| {
        [if (70..90).contains(&x) { 0.001 } else { 0.999 }]
    });
    let with_band = SceneEvidence {
        boundary_weight: Some(&band),
        ..s.evidence()
    };
    let undamped = MultistepParams {
        boundary_damping: Some(false),
        ..MultistepParams::default()
    };
    let damped = reconstruct_scene(&with_band, &MultistepParams::default()).unwrap();
    let off = reconstruct_scene(&with_band, &undamped).unwrap();
    // Without a weight of its own the scene's B_p comes from its labels; undamped solves
    // ignore that one too, so both undamped results are the same.
    let off_no_band = reconstruct_scene(&s.evidence(), &undamped).unwrap();
    assert_eq!(off.depth.as_slice(), off_no_band.depth.as_slice());
    let changed = damped
        .depth
        .as_slice()
        .iter()
        .zip(off.depth.as_slice())
        .filter(|(a, b)| (*a - *b).abs() > 1e-5)
        .count();
    assert!(changed > 0, "the band of B_p = 0.001 changed no pixel");
    assert_eq!(
        MultistepParams::default().boundary_damping,
        None,
        "the crate damps unless told"
    );
}
