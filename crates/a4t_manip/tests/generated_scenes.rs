//! Proposals from the generator's ground truth (depth, normals, instances, affordances;
//! `a4t_synth` in memory) judged by the geometric criteria against the same scenes' exact
//! geometry: with perfect inputs the paper's definitions must mostly succeed. The rates
//! are measured and printed; the floors are the (≥ 80 % for pick and pour on
//! ground truth).

use a4t_core::Pose;
use a4t_geom::Plane;
use a4t_io::dataset::SceneSample;
use a4t_manip::eval::{CriteriaConfig, SceneScore, Truth, score_frame};
use a4t_manip::{ProposalConfig, SceneInputs, propose};
use a4t_synth::{SynthConfig, generate_scene};

fn scenes(count: u32) -> Vec<SceneSample> {
    let mut cfg = SynthConfig::default();
    cfg.image.width = 640;
    cfg.image.height = 360;
    cfg.output.write_preview = false;
    (0..count)
        .map(|i| generate_scene(&cfg, 41, i).sample)
        .collect()
}

fn table_of(s: &SceneSample) -> Plane {
    let t = &s.annotation.table_plane_camera;
    Plane::from_point_normal(t.point_m, t.normal).unwrap()
}

/// Which depth the proposals read.
#[derive(Clone, Copy)]
enum Depth {
    Truth,
    Raw,
}

fn score(
    samples: &[SceneSample],
    depth: Depth,
    with_table: bool,
    robot: Option<&Pose>,
) -> SceneScore {
    score_with(samples, depth, with_table, robot, false)
}

fn score_with(
    samples: &[SceneSample],
    depth: Depth,
    with_table: bool,
    robot: Option<&Pose>,
    physics: bool,
) -> SceneScore {
    let config = ProposalConfig::default();
    let mut total = SceneScore::default();
    for s in samples {
        let table = table_of(s);
        let inputs = SceneInputs {
            depth: match depth {
                Depth::Truth => &s.gt_depth,
                Depth::Raw => &s.raw_depth,
            },
            instances: &s.instances,
            affordance: &s.affordance,
            normals: &s.normals,
            intrinsics: &s.intrinsics,
            table: with_table.then_some(&table),
            robot_from_camera: robot,
        };
        let proposals = propose(&inputs, &config).unwrap();
        let json = serde_json::to_string(&proposals).unwrap();
        assert!(!json.contains("NaN"));
        if robot.is_some() {
            assert!(!json.contains("\"robot\":null"));
        }
        let truth = Truth {
            annotation: &s.annotation,
            instances: &s.instances,
        };
        let criteria = CriteriaConfig::default();
        let sc = if physics {
            physics_score(&proposals, &s.instances, &truth, &config, &criteria)
        } else {
            score_frame(&proposals, &s.instances, &truth, &config.gripper, &criteria).unwrap()
        };
        total.merge(&sc);
    }
    total
}

fn print(what: &str, total: &SceneScore) {
    for (name, t) in [
        ("pick", &total.pick),
        ("pour", &total.pour),
        ("stack", &total.stack),
    ] {
        println!(
            "{what} {name}: {}/{} ({:.1} %), failures {:?}, not posed {:?}",
            t.successes,
            t.attempts,
            t.rate_percent().unwrap_or(0.0),
            t.failures,
            t.not_posed
        );
    }
}

#[test]
fn test_ground_truth_proposals_mostly_succeed_and_raw_depth_does_not() {
    let samples = scenes(12);
    let table_from_camera = Pose::from_axes(
        [0.0, 0.0, 1.0],
        [0.0, -1.0, 0.0],
        [0.1, 0.0, 0.4],
        "robot_base",
    )
    .unwrap();
    let truth = score(&samples, Depth::Truth, true, Some(&table_from_camera));
    print("ground truth", &truth);
    assert!(truth.pick.attempts >= 10 && truth.pour.attempts >= 20 && truth.stack.attempts >= 10);
    assert!(truth.pick.rate_percent().unwrap() >= 80.0);
    assert!(truth.pour.rate_percent().unwrap() >= 90.0);
    // Measured 95 % (50 % before the levelled support approach and the rim centre).
    assert!(truth.stack.rate_percent().unwrap() >= 80.0);
    // The same scenes without the table plane (vertical = the camera's up): still mostly
    // right for pour (the rim plane needs no table).
    let no_table = score(&samples, Depth::Truth, false, None);
    print("ground truth, no table", &no_table);
    assert!(no_table.pour.rate_percent().unwrap() >= 80.0);
    // The raw sensor depth on glass (mostly missing or reading the background): the
    // paper's RealSense row — pouring fails far more often.
    let raw = score(&samples, Depth::Raw, true, None);
    print("raw depth", &raw);
    assert_eq!(raw.pour.attempts, truth.pour.attempts);
    assert!(raw.pour.rate_percent().unwrap() + 30.0 <= truth.pour.rate_percent().unwrap());
}

#[cfg(feature = "physics")]
fn physics_score(
    proposals: &a4t_manip::FrameProposals,
    instances: &a4t_core::LabelMap,
    truth: &Truth<'_>,
    config: &ProposalConfig,
    criteria: &CriteriaConfig,
) -> SceneScore {
    use a4t_manip::eval::physics::PhysicsConfig;
    let physics = PhysicsConfig::default();
    a4t_manip::eval::score_frame_with_physics(
        proposals,
        instances,
        truth,
        &config.gripper,
        criteria,
        &physics,
    )
    .unwrap()
}

#[cfg(not(feature = "physics"))]
fn physics_score(
    _: &a4t_manip::FrameProposals,
    _: &a4t_core::LabelMap,
    _: &Truth<'_>,
    _: &ProposalConfig,
    _: &CriteriaConfig,
) -> SceneScore {
    unreachable!("the physics check is not built")
}

/// The physics check on the same attempts: ground-truth pours land the candies in the
/// true container, and the counts are those of the geometric criteria.
#[cfg(feature = "physics")]
#[test]
fn test_ground_truth_pours_land_the_candies_inside_in_the_physics_check() {
    let samples = scenes(12);
    let truth = score_with(&samples, Depth::Truth, true, None, true);
    print("ground truth, physics", &truth);
    eprintln!(
        "physics: pour {:?} % of {}, stack {:?} % of {}",
        truth.pour_physics.rate_percent(),
        truth.pour_physics.attempts,
        truth.stack_physics.rate_percent(),
        truth.stack_physics.attempts
    );
    assert_eq!(truth.pour_physics.attempts, truth.pour.attempts);
    assert_eq!(truth.stack_physics.attempts, truth.stack.attempts);
    assert!(truth.pour_physics.rate_percent().unwrap() >= 90.0);
    // Measured 95 %.
    assert!(truth.stack_physics.rate_percent().unwrap() >= 80.0);
}
