//! The pipeline's manipulation proposals: the same as `a4t_manip::propose` on the
//! result's depth, perception and table; in `result.json`; as axis points in
//! `proposals.ply` (a valid, empty file when there is nothing to draw); and drawn over the
//! RGB of the panel; the panel also draws the boundary labels.

use a4t_manip::{FrameProposals, ProposalConfig, SceneInputs, propose};
use a4t_pipeline::output::{FRAME_FILES, proposals_cloud, write_frame_outputs};
use a4t_pipeline::panel::{render_frame_panel, render_result_panel};
use a4t_pipeline::{OraclePerception, Pipeline, PipelineConfig, frames};
use a4t_synth::{SynthConfig, generate_scene};

#[test]
fn test_proposals_reach_the_result_the_json_the_ply_and_the_panel() {
    let mut cfg = SynthConfig::default();
    cfg.image.width = 320;
    cfg.image.height = 180;
    cfg.output.write_preview = false;
    let sample = generate_scene(&cfg, 21, 0).sample;
    let (frame, truth) = frames::scene_frame(&sample).unwrap();
    let pipeline = Pipeline::new(OraclePerception, PipelineConfig::default());
    let result = pipeline.run_with_truth(&frame, Some(&truth)).unwrap();

    let inputs = SceneInputs {
        depth: &result.depth,
        instances: &result.perception.objects.instances,
        affordance: &result.perception.objects.affordance,
        normals: &result.perception.normals,
        intrinsics: &frame.intrinsics,
        table: result.table.as_ref(),
        robot_from_camera: None,
    };
    let expected = propose(&inputs, &ProposalConfig::default()).unwrap();
    assert_eq!(result.proposals, expected);
    assert_eq!(result.proposals.objects.len(), result.objects.len());
    let poses = result.proposals.poses();
    assert!(
        !poses.is_empty(),
        "no pose on scene 0: {:?}",
        result.proposals
    );

    let dir = tempfile::tempdir().unwrap();
    write_frame_outputs(dir.path(), &frame, &result, Some(&truth), 4000.0).unwrap();
    assert!(FRAME_FILES.contains(&"proposals.ply"));
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("result.json")).unwrap()).unwrap();
    let objects = json["proposals"]["objects"].as_array().unwrap();
    assert_eq!(objects.len(), result.proposals.objects.len());
    assert!(objects[0]["pour"]["status"].is_string());

    // 21 points on each of the three 5 cm axes of every pose, the first at the origin.
    let cloud = a4t_io::ply::read_ply(&dir.path().join("proposals.ply")).unwrap();
    assert_eq!(cloud.len(), 63 * poses.len());
    let t = poses[0].2.translation_m;
    for (got, want) in cloud.points[0].iter().zip(t) {
        assert!((*got as f64 - want).abs() < 1e-6);
    }
    let x_end = cloud.points[20];
    let length: f64 = (0..3)
        .map(|k| (x_end[k] as f64 - t[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!((length - 0.05).abs() < 1e-6, "{length}");
    assert_eq!(cloud.colors.as_ref().unwrap()[0], [230, 30, 30]);

    // Nothing to draw: a valid PLY with no points.
    let empty = dir.path().join("empty.ply");
    a4t_io::ply::write_ply(&empty, &proposals_cloud(&FrameProposals::default())).unwrap();
    assert!(a4t_io::ply::read_ply(&empty).unwrap().is_empty());

    // The poses are drawn: the tiles of the result's panel differ from the plain one's
    // (compared above the notes, which say more with poses).
    let plain = render_frame_panel(&frame, &result.perception, &result.depth, Some(&truth));
    let drawn = render_result_panel(&frame, &result, Some(&truth));
    assert_eq!(plain.width(), drawn.width());
    let tiles = 3 * plain.width() * (plain.height() - 40);
    assert_ne!(plain.as_slice()[..tiles], drawn.as_slice()[..tiles]);

    // The boundary labels the reconstruction used are drawn: without them the tiles differ.
    assert!(
        result
            .perception
            .boundaries
            .labels
            .as_slice()
            .iter()
            .any(|&l| l != 0)
    );
    let mut unlabelled = result.perception.clone();
    unlabelled.boundaries.labels = unlabelled.boundaries.labels.map(|_| [0]);
    let bare = render_frame_panel(&frame, &unlabelled, &result.depth, Some(&truth));
    assert_eq!(bare.size(), plain.size());
    assert_ne!(plain.as_slice()[..tiles], bare.as_slice()[..tiles]);
}
