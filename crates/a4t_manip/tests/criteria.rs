//! The geometric criteria on hand-placed poses around hand-built cups whose answers are
//! worked out here independently (distances, angles and widths by hand or by a separate
//! closed form), including the cases that must fail.

mod common;

use a4t_core::Pose;
use a4t_core::pose::{dot, normalize};
use a4t_io::dataset::CrossSection;
use a4t_manip::GripperConfig;
use a4t_manip::eval::criteria::{PickFailure, PourFailure, StackFailure};
use a4t_manip::eval::{CriteriaConfig, TrueContainer, check_pick, check_pour, check_stack};
use common::{Cylinder, annotation, camera, compose};

/// A level camera 0.5 m in front of the origin (on −y), looking along +y.
fn level_camera() -> Pose {
    camera([0.0, 0.0, 0.05], 0.5, 0.0)
}

fn container(cy: &Cylinder, cam: &Pose) -> TrueContainer {
    TrueContainer::from_annotation(&annotation(cy, 1, cam, None)).unwrap()
}

/// A camera-frame gripper pose from a table-frame approach `z`, up hint `y` and centre `t`.
fn pose(cam: &Pose, z: [f64; 3], t: [f64; 3]) -> Pose {
    let in_table = Pose::from_axes(z, [0.0, 0.0, 1.0], t, "table")
        .or_else(|_| Pose::from_axes(z, [0.0, 1.0, 0.0], t, "table"))
        .unwrap();
    compose(cam, &in_table)
}

fn gripper() -> GripperConfig {
    GripperConfig::default()
}

#[test]
fn test_pick_on_the_wall_succeeds_with_the_numbers_worked_by_hand() {
    let cam = level_camera();
    let cup = container(&Cylinder::cup([0.0, 0.0], 0.035), &cam);
    // 1 cm behind the front of the wall (y = −0.035), halfway up, towards the axis.
    let p = pose(&cam, [0.0, 1.0, 0.0], [0.0, -0.025, 0.05]);
    let c = check_pick(&p, &cup, &gripper(), &CriteriaConfig::default().pick);
    assert!(c.success(), "{c:?}");
    assert!((c.height_m - 0.05).abs() < 1e-9);
    assert!((c.depth_behind_surface_m - 0.01).abs() < 2e-6, "{c:?}");
    assert!(c.approach_error_deg < 0.01, "{c:?}");
    assert!((c.opening_needed_m - 0.07).abs() < 1e-9, "{c:?}");
}

#[test]
fn test_picks_that_must_fail() {
    let cam = level_camera();
    let tol = CriteriaConfig::default().pick;
    let cup = container(&Cylinder::cup([0.0, 0.0], 0.035), &cam);
    let fails = |p: &Pose, cup: &TrueContainer, what: PickFailure| {
        let c = check_pick(p, cup, &gripper(), &tol);
        assert!(c.failures.contains(&what), "expected {what:?}: {c:?}");
    };
    // On the table beside the cup: the approach never meets it.
    fails(
        &pose(&cam, [0.0, 1.0, 0.0], [0.06, -0.03, 0.0]),
        &cup,
        PickFailure::InFrontOfWall,
    );
    // On the table in front of it, 2.5 cm short of the wall.
    fails(
        &pose(&cam, [0.0, 1.0, 0.0], [0.0, -0.06, 0.0]),
        &cup,
        PickFailure::InFrontOfWall,
    );
    // 2 mm below the rim: inside the 5 mm margin.
    fails(
        &pose(&cam, [0.0, 1.0, 0.0], [0.0, -0.025, 0.098]),
        &cup,
        PickFailure::OffWallBand,
    );
    // Under the table.
    fails(
        &pose(&cam, [0.0, 1.0, 0.0], [0.0, -0.025, -0.01]),
        &cup,
        PickFailure::OffWallBand,
    );
    // Jaws 1 cm off-centre on a 4 cm cup: they need 2 (0.01 + 0.04) = 0.10 m > 0.085.
    let wide = container(&Cylinder::cup([0.0, 0.0], 0.04), &cam);
    let c = check_pick(
        &pose(&cam, [0.0, 1.0, 0.0], [0.01, -0.03, 0.05]),
        &wide,
        &gripper(),
        &tol,
    );
    assert!((c.opening_needed_m - 0.10).abs() < 1e-9, "{c:?}");
    assert_eq!(c.failures, vec![PickFailure::TooWide]);
    let centred = check_pick(
        &pose(&cam, [0.0, 1.0, 0.0], [0.0, -0.03, 0.05]),
        &wide,
        &gripper(),
        &tol,
    );
    assert!(centred.success(), "{centred:?}");
    // The centre on the axis of a 4.2 cm cup: 4.2 cm behind the wall, past the fingers.
    let deep = container(&Cylinder::cup([0.0, 0.0], 0.042), &cam);
    fails(
        &pose(&cam, [0.0, 1.0, 0.0], [0.0, 0.0, 0.05]),
        &deep,
        PickFailure::PalmHitsObject,
    );
}

/// The approach error against a closed form: the line through t along the yawed z meets
/// the circle |p| = R at the larger root s of |t − s z|² = R²; the error is the angle
/// between z and −p/R there.
#[test]
fn test_approach_error_matches_the_closed_form() {
    let cam = level_camera();
    let tol = CriteriaConfig::default().pick;
    let r = 0.035;
    let cup = container(&Cylinder::cup([0.0, 0.0], r), &cam);
    let t = [0.0, -0.025, 0.05];
    for (yaw_deg, ok) in [(10.0, true), (20.0, true), (40.0, false)] {
        let a: f64 = f64::to_radians(yaw_deg);
        let z = [a.sin(), a.cos(), 0.0];
        let (b, c) = (
            -(t[0] * z[0] + t[1] * z[1]),
            t[0] * t[0] + t[1] * t[1] - r * r,
        );
        let s = -b + (b * b - c).sqrt();
        let q = [t[0] - s * z[0], t[1] - s * z[1], 0.0];
        let n = normalize(q).unwrap();
        let want = (-dot(z, n)).acos().to_degrees();
        let check = check_pick(&pose(&cam, z, t), &cup, &gripper(), &tol);
        assert!(
            (check.approach_error_deg - want).abs() < 0.05,
            "{yaw_deg}°: {} vs {want}",
            check.approach_error_deg
        );
        assert!((check.depth_behind_surface_m - s).abs() < 2e-5);
        assert_eq!(
            !check.failures.contains(&PickFailure::ApproachOffNormal),
            ok,
            "{yaw_deg}°: {check:?}"
        );
    }
}

#[test]
fn test_width_of_a_rounded_rectangle_depends_on_the_jaw_axis() {
    let cam = level_camera();
    let mut ann = annotation(&Cylinder::cup([0.0, 0.0], 0.05), 1, &cam, None);
    let rect = |z: f64| CrossSection {
        z_m: z,
        half_x_m: 0.05,
        half_y_m: 0.03,
        corner_radius_m: 0.01,
    };
    ann.shape.outer = vec![rect(0.0), rect(0.1)];
    let cup = TrueContainer::from_annotation(&ann).unwrap();
    let tol = CriteriaConfig::default().pick;
    // Approach along +y: jaws along x, across 2·0.05 = 0.10 m.
    let c = check_pick(
        &pose(&cam, [0.0, 1.0, 0.0], [0.0, -0.02, 0.05]),
        &cup,
        &gripper(),
        &tol,
    );
    assert!((c.opening_needed_m - 0.10).abs() < 1e-9, "{c:?}");
    assert!(c.failures.contains(&PickFailure::TooWide));
    // Approach along +x: jaws along y, across 0.06 m.
    let c = check_pick(
        &pose(&cam, [1.0, 0.0, 0.0], [-0.04, 0.0, 0.05]),
        &cup,
        &gripper(),
        &tol,
    );
    assert!((c.opening_needed_m - 0.06).abs() < 1e-9, "{c:?}");
    assert!(c.success(), "{c:?}");
}

#[test]
fn test_pour_inside_the_opening_and_the_cases_that_must_fail() {
    let cam = level_camera();
    let tol = CriteriaConfig::default().pour;
    // Opening radius 0.035 − 0.003 = 0.032; margin 1 cm → within 2.2 cm of the axis.
    let cup = container(&Cylinder::cup([0.0, 0.0], 0.035), &cam);
    let down = [0.0, 0.0, -1.0];
    let check = |x: f64, z: f64| check_pour(&pose(&cam, down, [x, 0.0, z]), &cup, &tol);
    let c = check(0.0, 0.11);
    assert!(c.success(), "{c:?}");
    assert!(
        (c.inside_opening_m - 0.032).abs() < 1e-9 && (c.height_above_rim_m - 0.01).abs() < 1e-9
    );
    assert!(c.tilt_deg < 1e-6);
    let c = check(0.021, 0.10);
    assert!(
        c.success() && (c.inside_opening_m - 0.011).abs() < 1e-9,
        "{c:?}"
    );
    assert_eq!(
        check(0.025, 0.10).failures,
        vec![PourFailure::OutsideOpening]
    );
    assert_eq!(
        check(0.05, 0.10).failures,
        vec![PourFailure::OutsideOpening]
    );
    assert_eq!(check(0.0, 0.09).failures, vec![PourFailure::BelowRim]);
    assert_eq!(check(0.0, 0.14).failures, vec![PourFailure::TooHigh]);
}

#[test]
fn test_stack_lands_the_held_axis_in_the_clearance_or_fails() {
    let cam = camera([0.0, 0.0, 0.05], 0.6, 30.0);
    let held_cy = Cylinder::cup([-0.1, 0.0], 0.025);
    let target_cy = Cylinder::cup([0.1, 0.0], 0.04);
    let held = container(&held_cy, &cam);
    let target = container(&target_cy, &cam);
    let cfg = CriteriaConfig::default();
    // Clearance: opening 0.04 − 0.003 = 0.037 minus the held base 0.025.
    let g_t = [-0.1, -0.015, 0.01];
    let grasp = pose(&cam, [0.0, 1.0, 0.0], g_t);
    // Move the held axis onto the target's, base 5 mm above its 0.10 m rim.
    let release_at = |dx: f64, dz: f64| {
        pose(
            &cam,
            [0.0, 1.0, 0.0],
            [g_t[0] + 0.2 + dx, g_t[1], g_t[2] + 0.105 + dz],
        )
    };
    let c = check_stack(
        &grasp,
        &release_at(0.0, 0.0),
        &held,
        &target,
        &gripper(),
        &cfg,
    );
    assert!(c.success(), "{c:?}");
    assert!((c.clearance_m - 0.012).abs() < 1e-9 && c.axis_offset_m < 1e-9);
    assert!((c.base_above_rim_m - 0.005).abs() < 1e-9);
    let c = check_stack(
        &grasp,
        &release_at(0.011, 0.0),
        &held,
        &target,
        &gripper(),
        &cfg,
    );
    assert!(c.success(), "{c:?}");
    let c = check_stack(
        &grasp,
        &release_at(0.015, 0.0),
        &held,
        &target,
        &gripper(),
        &cfg,
    );
    assert_eq!(c.failures, vec![StackFailure::AxisOutsideClearance]);
    let c = check_stack(
        &grasp,
        &release_at(0.0, -0.02),
        &held,
        &target,
        &gripper(),
        &cfg,
    );
    assert_eq!(c.failures, vec![StackFailure::BelowRim]);
    let c = check_stack(
        &grasp,
        &release_at(0.0, 0.03),
        &held,
        &target,
        &gripper(),
        &cfg,
    );
    assert_eq!(c.failures, vec![StackFailure::TooHigh]);
    // A held grasp on the table in front of the cup fails the stack too.
    let bad = pose(&cam, [0.0, 1.0, 0.0], [-0.1, -0.06, 0.0]);
    let c = check_stack(
        &bad,
        &release_at(0.0, 0.0),
        &held,
        &target,
        &gripper(),
        &cfg,
    );
    assert!(c.failures.contains(&StackFailure::HeldGraspFails), "{c:?}");
    // The wide cup into the narrow one cannot nest.
    let c = check_stack(
        &grasp,
        &release_at(0.0, 0.0),
        &target,
        &held,
        &gripper(),
        &cfg,
    );
    assert!(c.failures.contains(&StackFailure::NoClearance), "{c:?}");
}

#[test]
fn test_wall_tilt_of_a_flared_foot_matches_the_closed_form_and_a_level_grasp_there_fails() {
    let cam = camera([0.0, 0.0, 0.05], 0.6, 30.0);
    let cy = Cylinder::cup([0.0, 0.0], 0.05);
    let mut ann = annotation(&cy, 1, &cam, None);
    // A bowl-like foot: radius 0.03 m at the base to 0.05 m at 0.02 m (45° from vertical),
    // then a vertical wall to the rim.
    let ring = |z_m: f64, r: f64| CrossSection {
        z_m,
        half_x_m: r,
        half_y_m: r,
        corner_radius_m: r,
    };
    ann.shape.outer = vec![ring(0.0, 0.03), ring(0.02, 0.05), ring(cy.height, 0.05)];
    let bowl = TrueContainer::from_annotation(&ann).unwrap();
    let foot = bowl.steepest_wall_tilt_deg(0.0, 0.016);
    assert!((foot - 45.0).abs() < 0.1, "{foot}");
    // Above the foot the wall is vertical.
    let wall = bowl.steepest_wall_tilt_deg(0.03, 0.09);
    assert!(wall < 0.1, "{wall}");
    // Across the knee, the steeper piece counts.
    let knee = bowl.steepest_wall_tilt_deg(0.01, 0.05);
    assert!((knee - 45.0).abs() < 0.1, "{knee}");
    // The camera-side point of the foot at 1 cm (radius 0.04), approached level from the
    // camera's side, 5 mm deep: off the normal by the tilt.
    let dir = bowl.dir_to_object([0.0, 0.0, 1.0]);
    let h = dir[0].hypot(dir[1]);
    let (ux, uy) = (dir[0] / h, dir[1] / h);
    // The cup stands at the table's origin unrotated: its frame is the table's.
    let t = [-0.035 * ux, -0.035 * uy, 0.01];
    let grasp = pose(&cam, [ux, uy, 0.0], t);
    let c = check_pick(&grasp, &bowl, &gripper(), &CriteriaConfig::default().pick);
    assert!((c.approach_error_deg - 45.0).abs() < 0.5, "{c:?}");
    assert!(
        c.failures.contains(&PickFailure::ApproachOffNormal),
        "{c:?}"
    );
    // A straight cylinder is vertical everywhere.
    let straight = container(&cy, &cam);
    assert!(straight.steepest_wall_tilt_deg(0.0, cy.height) < 0.1);
}
