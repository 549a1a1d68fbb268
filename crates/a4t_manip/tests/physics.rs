//! The physics check (feature `physics`) on hand-built cups whose outcome is clear by
//! construction: candies poured over the opening land inside, poured beside the cup they
//! land on the table; a narrower cup released on the target's axis nests, released on the
//! rim or beside it does not; and the same attempt gives the same result twice.
#![cfg(feature = "physics")]

mod common;

use a4t_core::Pose;
use a4t_manip::eval::TrueContainer;
use a4t_manip::eval::physics::{PhysicsConfig, simulate_pour, simulate_stack};
use common::{Cylinder, annotation, camera, compose};

fn container(cy: &Cylinder, cam: &Pose) -> TrueContainer {
    TrueContainer::from_annotation(&annotation(cy, 1, cam, None)).unwrap()
}

/// A camera-frame pose at the table-frame point `t` (pointing down, as a pour pose).
fn at(cam: &Pose, t: [f64; 3]) -> Pose {
    let in_table = Pose::from_axes([0.0, 0.0, -1.0], [0.0, 1.0, 0.0], t, "table").unwrap();
    compose(cam, &in_table)
}

#[test]
fn test_pour_over_the_opening_lands_inside_and_beside_it_does_not() {
    let cam = camera([0.0, 0.0, 0.05], 0.5, 40.0);
    let cup = container(&Cylinder::cup([0.0, 0.0], 0.04), &cam);
    let cfg = PhysicsConfig::default();
    // 2 cm above the 0.10 m rim, on the axis.
    let over = simulate_pour(&at(&cam, [0.0, 0.0, 0.12]), &cup, &cfg).unwrap();
    assert!(over.success, "{over:?}");
    assert_eq!(over.candies, cfg.candies);
    assert!(over.inside >= cfg.candies - 2, "{over:?}");
    // 5 cm beside the outer wall.
    let beside = simulate_pour(&at(&cam, [0.09, 0.0, 0.12]), &cup, &cfg).unwrap();
    assert!(!beside.success, "{beside:?}");
    assert_eq!(beside.inside, 0, "{beside:?}");
    // Deterministic.
    let again = simulate_pour(&at(&cam, [0.0, 0.0, 0.12]), &cup, &cfg).unwrap();
    assert_eq!(again, over);
}

#[test]
fn test_a_narrower_cup_released_on_the_axis_nests_and_off_it_does_not() {
    let cam = camera([0.0, 0.0, 0.05], 0.6, 30.0);
    let held = container(&Cylinder::cup([-0.1, 0.0], 0.025), &cam);
    let target = container(&Cylinder::cup([0.1, 0.0], 0.04), &cam);
    let cfg = PhysicsConfig::default();
    // Grasped at the held cup's base centre height 1 cm, carried by (0.2 + dx, 0, 0.105):
    // its base 5 mm above the target's rim, its axis dx from the target's.
    let grasp = at(&cam, [-0.1, 0.0, 0.01]);
    let release = |dx: f64| at(&cam, [0.1 + dx, 0.0, 0.115]);
    let nested = simulate_stack(&grasp, &release(0.0), &held, &target, &cfg).unwrap();
    assert!(nested.success, "{nested:?}");
    // It fell to the target's floor: 0.10 m rim, 6 mm floor.
    assert!(
        (nested.base_above_rim_m + 0.094).abs() < 0.003,
        "{nested:?}"
    );
    assert!(
        nested.tilt_deg < 2.0 && nested.axis_offset_m < 0.013,
        "{nested:?}"
    );
    // On the rim (axis 4 cm off, the held wall over the target's wall) and beside it.
    for dx in [0.04, 0.1] {
        let off = simulate_stack(&grasp, &release(dx), &held, &target, &cfg).unwrap();
        assert!(!off.success, "dx {dx}: {off:?}");
    }
    let again = simulate_stack(&grasp, &release(0.0), &held, &target, &cfg).unwrap();
    assert_eq!(again, nested);
}
