//! Proposals on hand-built scenes (exactly ray-cast open cylinders on a table, see
//! `common`) whose answers are known from the geometry: where the rim centre and the wall
//! are, which way is in and up; the refusals with their reasons; and the Table III
//! scoring of the same scenes.

mod common;

use a4t_core::labels::Affordance;
use a4t_core::pose::{dot, sub};
use a4t_core::{DepthMap, ImageSize, Pose};
use a4t_manip::eval::{
    CriteriaConfig, PickCheck, TrueContainer, Truth, check_pick, check_pour, score_frame,
};
use a4t_manip::proposal::ApproachPoint;
use a4t_manip::{FrameProposals, NoProposal, ProposalConfig, SceneInputs, UpSource, propose};
use common::{Cylinder, Scene, angle_deg, annotation, camera, invert, render, to_table};

fn one_cup(radius: f64) -> Scene {
    let cam = camera([0.0, 0.0, 0.05], 0.5, 45.0);
    render(
        &[Cylinder::cup([0.0, 0.0], radius)],
        &cam,
        ImageSize::new(640, 360),
    )
}

fn run(scene: &Scene, depth: &DepthMap, table: bool, robot: Option<&Pose>) -> FrameProposals {
    let plane = common::table_plane(&scene.camera_from_table);
    let inputs = SceneInputs {
        depth,
        instances: &scene.instances,
        affordance: &scene.affordance,
        normals: &scene.normals,
        intrinsics: &scene.intrinsics,
        table: table.then_some(&plane),
        robot_from_camera: robot,
    };
    propose(&inputs, &ProposalConfig::default()).unwrap()
}

/// The leftmost and rightmost column of the scene's pixels labelled `region` (an id).
fn column_span(scene: &Scene, region: u8) -> (usize, usize) {
    let w = scene.affordance.width();
    let cols = (0..scene.affordance.as_slice().len())
        .filter(|&i| scene.affordance.as_slice()[i] == region)
        .map(|i| i % w);
    let (lo, hi) = cols.fold((usize::MAX, 0), |(lo, hi), x| (lo.min(x), hi.max(x)));
    assert!(lo <= hi, "no pixel of region {region}");
    (lo, hi)
}

/// The scene's one cup as the criteria see it.
fn true_cup(scene: &Scene) -> TrueContainer {
    let cup = scene.cylinders[0];
    TrueContainer::from_annotation(&annotation(&cup, 1, &scene.camera_from_table, None)).unwrap()
}

/// The pick criterion with the default gripper and tolerances.
fn pick_check(pose: &Pose, truth: &TrueContainer) -> PickCheck {
    check_pick(
        pose,
        truth,
        &ProposalConfig::default().gripper,
        &CriteriaConfig::default().pick,
    )
}

#[test]
fn test_one_cup_pour_pick_and_support_grasp_match_the_geometry() {
    let scene = one_cup(0.035);
    let cup = scene.cylinders[0];
    let table_from_camera = invert(&scene.camera_from_table, "table");
    let p = run(&scene, &scene.depth, true, Some(&table_from_camera));
    assert_eq!(p.objects.len(), 1);
    assert!(p.stacks.is_empty());
    let o = &p.objects[0];

    // Pour: T `pour_clearance_m` above the rim centre (0, 0, H) (the circle's centre,
    // exact to a fraction of a millimetre), z straight down, y in the vertical plane of
    // the camera's line of sight (here the table's y-z plane: no x component).
    let pour = o.pour.proposed().expect("a pour pose");
    let t = pour.pose.robot.as_ref().unwrap().translation_m;
    let t_check = table_from_camera.transform_point(pour.pose.camera.translation_m);
    assert!(sub(t, t_check).iter().all(|d| d.abs() < 1e-12));
    assert!(t[0].hypot(t[1]) < 0.001, "pour point {t:?}");
    let clearance = ProposalConfig::default().pour_clearance_m;
    assert!(
        (t[2] - cup.height - clearance).abs() < 0.001,
        "pour point {t:?}"
    );
    let centre = table_from_camera.transform_point(pour.rim_centre_m);
    assert!(centre[0].hypot(centre[1]) < 0.001 && (centre[2] - cup.height).abs() < 0.001);
    let z = to_table(&scene.camera_from_table, pour.pose.camera.axis(2));
    assert!(angle_deg(z, [0.0, 0.0, -1.0]) < 1.0, "pour z {z:?}");
    let y = to_table(&scene.camera_from_table, pour.pose.camera.axis(1));
    assert!(y[0].abs() < 1e-6, "pour y {y:?}");
    assert!((pour.opening_width_m - 2.0 * (cup.radius - cup.wall / 2.0)).abs() < 0.004);
    assert_eq!(pour.up, UpSource::Table);

    // Pick: approach horizontal towards the axis from the camera's side (+y in the table
    // frame), y up, jaws along x; the width across the jaws is the diameter.
    let pick = o.pick.proposed().expect("a pick");
    let z = to_table(&scene.camera_from_table, pick.pose.camera.axis(2));
    let y = to_table(&scene.camera_from_table, pick.pose.camera.axis(1));
    assert!(angle_deg(z, [0.0, 1.0, 0.0]) < 3.0, "pick z {z:?}");
    assert!(angle_deg(y, [0.0, 0.0, 1.0]) < 3.0, "pick y {y:?}");
    assert!(
        (pick.width_across_jaws_m - 2.0 * cup.radius).abs() < 0.003,
        "{pick:?}"
    );
    let t = table_from_camera.transform_point(pick.pose.camera.translation_m);
    assert!(t[2] > cup.band && t[2] < cup.height, "pick centre {t:?}");
    assert!((pick.height_above_table_m.unwrap() - t[2]).abs() < 1e-9);

    // Support grasp: the same approach, inside the support band.
    let support = o.support_grasp.proposed().expect("a support grasp");
    let t = table_from_camera.transform_point(support.pose.camera.translation_m);
    assert!(t[2] > 0.0 && t[2] <= cup.band, "support centre {t:?}");

    // The criteria on the true solid agree.
    let solid = true_cup(&scene);
    let cfg = CriteriaConfig::default();
    let gripper = ProposalConfig::default().gripper;
    assert!(check_pour(&pour.pose.camera, &solid, &cfg.pour).success());
    assert!(check_pick(&pick.pose.camera, &solid, &gripper, &cfg.pick).success());
    assert!(check_pick(&support.pose.camera, &solid, &gripper, &cfg.pick).success());

    let json = serde_json::to_value(&p).unwrap();
    assert_eq!(json["objects"][0]["pour"]["status"], "proposed");
    assert_eq!(
        json["objects"][0]["pick"]["pose"]["robot"]["frame_id"],
        "table"
    );
}

#[test]
fn test_without_a_table_vertical_is_the_camera_up() {
    let scene = one_cup(0.035);
    let p = run(&scene, &scene.depth, false, None);
    let pour = p.objects[0].pour.proposed().expect("a pour pose");
    assert_eq!(pour.up, UpSource::CameraUp);
    // z still along the true rim normal (the plane fit does not need the table), down.
    let z = to_table(&scene.camera_from_table, pour.pose.camera.axis(2));
    assert!(angle_deg(z, [0.0, 0.0, -1.0]) < 1.0, "{z:?}");
    assert!(pour.pose.robot.is_none());
}

#[test]
fn test_refusals_name_their_reason() {
    let scene = one_cup(0.035);
    // No contain region: nothing to pour into.
    let mut no_contain = scene.affordance.clone();
    for a in no_contain.as_mut_slice() {
        if *a == Affordance::Contain.id() {
            *a = Affordance::WrapGrasp.id();
        }
    }
    let plane = common::table_plane(&scene.camera_from_table);
    let config = ProposalConfig::default();
    let inputs = SceneInputs {
        depth: &scene.depth,
        instances: &scene.instances,
        affordance: &no_contain,
        normals: &scene.normals,
        intrinsics: &scene.intrinsics,
        table: Some(&plane),
        robot_from_camera: None,
    };
    let p = propose(&inputs, &config).unwrap();
    assert_eq!(
        p.objects[0].pour.reason(),
        Some(&NoProposal::NoRegion {
            region: Affordance::Contain
        })
    );

    // The object's depth missing (NaN and 0, as a sensor on glass): no pose, no NaN.
    let mut holes = scene.depth.clone();
    for (d, &k) in holes
        .as_mut_slice()
        .iter_mut()
        .zip(scene.instances.as_slice())
    {
        if k == 1 {
            *d = if d.to_bits() % 2 == 0 { f32::NAN } else { 0.0 };
        }
    }
    let p = run(&scene, &holes, true, None);
    for outcome in [
        p.objects[0].pick.reason(),
        p.objects[0].pour.reason(),
        p.objects[0].support_grasp.reason(),
    ] {
        assert!(
            matches!(outcome, Some(NoProposal::TooFewPoints { points: 0, .. })),
            "{outcome:?}"
        );
    }
    assert!(!serde_json::to_string(&p).unwrap().contains("NaN"));

    // Wider than the 85 mm stroke. Seen from the camera's horizontal distance d to the
    // axis, the silhouette is the chord 2R·√(1 − R²/d²); the pixel grid trims up to half
    // a pixel (≈ 0.5 mm here) a side.
    let wide = one_cup(0.06);
    let p = run(&wide, &wide.depth, true, None);
    let c = invert(&wide.camera_from_table, "table").translation_m;
    let d = c[0].hypot(c[1]);
    let chord = 2.0 * 0.06 * (1.0 - (0.06 / d).powi(2)).sqrt();
    match p.objects[0].pick.reason() {
        Some(NoProposal::TooWide {
            opening_needed_m, ..
        }) => assert!(
            (opening_needed_m - chord).abs() < 0.004,
            "{opening_needed_m} vs {chord}"
        ),
        other => panic!("expected TooWide, got {other:?}"),
    }

    // A table plane 2 cm above the rim: every pose is under it.
    let raised = a4t_geom::Plane {
        offset: plane.offset - 0.12,
        ..plane
    };
    let inputs = SceneInputs {
        table: Some(&raised),
        affordance: &scene.affordance,
        ..inputs
    };
    let p = propose(&inputs, &config).unwrap();
    assert!(matches!(
        p.objects[0].pick.reason(),
        Some(NoProposal::HitsTable {
            point: ApproachPoint::Pose,
            ..
        })
    ));
}

#[test]
fn test_stack_proposed_one_way_and_refused_the_other() {
    let cam = camera([0.0, 0.0, 0.05], 0.6, 45.0);
    let cups = [
        Cylinder::cup([-0.09, 0.0], 0.025),
        Cylinder::cup([0.09, 0.0], 0.04),
    ];
    let scene = render(&cups, &cam, ImageSize::new(640, 360));
    let p = run(&scene, &scene.depth, true, None);
    assert_eq!(p.stacks.len(), 2);
    let small_into_big = p.stack(1, 2).unwrap();
    let place = small_into_big.place.proposed().expect("a release pose");
    // Independently: the held axis goes from (−0.09, 0) to (0.09, 0), its base to 5 mm
    // above the 0.10 m rim, so the gripper moves by (0.18, 0, 0.105 − base offset).
    let table_from_camera = invert(&cam, "table");
    let grasp = p.object(1).unwrap().support_grasp.proposed().unwrap();
    let g = table_from_camera.transform_point(grasp.pose.camera.translation_m);
    let s = table_from_camera.transform_point(place.pose.camera.translation_m);
    let moved = sub(s, g);
    assert!(
        (moved[0] - 0.18).abs() < 0.004 && moved[1].abs() < 0.004,
        "{moved:?}"
    );
    assert!(
        (s[2] - (cups[1].height + 0.005 + g[2])).abs() < 0.002,
        "{s:?}"
    );
    assert!(dot(place.pose.camera.axis(2), grasp.pose.camera.axis(2)) > 1.0 - 1e-12);
    assert!(matches!(
        p.stack(2, 1).unwrap().place.reason(),
        Some(NoProposal::HeldWiderThanOpening { .. })
    ));

    // Table III scoring of the scene: both picks, both pours, the one nesting pair.
    let annotation = common::scene_annotation(&scene);
    let truth = Truth {
        annotation: &annotation,
        instances: &scene.instances,
    };
    let gripper = ProposalConfig::default().gripper;
    let cfg = CriteriaConfig::default();
    let score = score_frame(&p, &scene.instances, &truth, &gripper, &cfg).unwrap();
    assert_eq!(
        (score.pick.attempts, score.pick.successes),
        (2, 2),
        "{score:?}"
    );
    assert_eq!(
        (score.pour.attempts, score.pour.successes),
        (2, 2),
        "{score:?}"
    );
    assert_eq!(
        (score.stack.attempts, score.stack.successes),
        (1, 1),
        "{score:?}"
    );

    // Perceived ids swapped: matched by overlap, the same result.
    let swapped = scene.instances.map(|k| {
        [match k[0] {
            1 => 2,
            2 => 1,
            k => k,
        }]
    });
    let inputs = SceneInputs {
        depth: &scene.depth,
        instances: &swapped,
        affordance: &scene.affordance,
        normals: &scene.normals,
        intrinsics: &scene.intrinsics,
        table: Some(&common::table_plane(&cam)),
        robot_from_camera: None,
    };
    let p2 = propose(&inputs, &ProposalConfig::default()).unwrap();
    let score2 = score_frame(&p2, &swapped, &truth, &gripper, &cfg).unwrap();
    assert_eq!(score2.stack.successes, 1, "{score2:?}");
    assert_eq!(score2.pick.successes + score2.pour.successes, 4);

    // Nothing perceived: every attempt fails as unmatched.
    let empty = scene.instances.map(|_| [0]);
    let score3 = score_frame(&FrameProposals::default(), &empty, &truth, &gripper, &cfg).unwrap();
    assert_eq!(
        score3.pick.successes + score3.pour.successes + score3.stack.successes,
        0
    );
    assert_eq!(score3.pour.failures.get("no_match"), Some(&2));
}

/// A predicted mask that spills onto the table around the cup (here: every table pixel
/// within 6 px of it labelled wrap-grasp of the cup) neither widens the cup nor pulls the
/// grasp onto the table: points on the table plane are the table's.
#[test]
fn test_a_mask_spilling_onto_the_table_is_ignored() {
    let scene = one_cup(0.035);
    let clean = run(&scene, &scene.depth, true, None);
    let (w, h) = (scene.instances.width(), scene.instances.height());
    let (mut inst, mut aff) = (scene.instances.clone(), scene.affordance.clone());
    for y in 0..h {
        for x in 0..w {
            if scene.instances.get(y, x) != 0 {
                continue;
            }
            let near = (y.saturating_sub(6)..(y + 7).min(h)).any(|yy| {
                (x.saturating_sub(6)..(x + 7).min(w)).any(|xx| scene.instances.get(yy, xx) == 1)
            });
            if near {
                inst.set(y, x, 1);
                aff.set(y, x, Affordance::WrapGrasp.id());
            }
        }
    }
    let plane = common::table_plane(&scene.camera_from_table);
    let inputs = SceneInputs {
        depth: &scene.depth,
        instances: &inst,
        affordance: &aff,
        normals: &scene.normals,
        intrinsics: &scene.intrinsics,
        table: Some(&plane),
        robot_from_camera: None,
    };
    let spilled = propose(&inputs, &ProposalConfig::default()).unwrap();
    let (a, b) = (
        clean.objects[0].pick.proposed().unwrap(),
        spilled.objects[0].pick.proposed().expect("still a pick"),
    );
    assert!(
        (a.width_across_jaws_m - b.width_across_jaws_m).abs() < 0.002,
        "{a:?} vs {b:?}"
    );
    let d = sub(a.pose.camera.translation_m, b.pose.camera.translation_m);
    assert!(dot(d, d).sqrt() < 0.003, "moved by {d:?}");
    // Without the table plane the spill is part of the object: wider, off by more.
    let no_table = SceneInputs {
        table: None,
        ..inputs
    };
    let loose = propose(&no_table, &ProposalConfig::default()).unwrap();
    let width = |p: &FrameProposals| p.objects[0].pick.proposed().map(|g| g.width_across_jaws_m);
    assert!(width(&loose).is_none_or(|w| w > a.width_across_jaws_m + 0.005));
}

/// The pick centres its jaws on the object's extent across them: with the left 40 % of
/// the wrap-grasp region unlabelled (occluded, or missed by a predicted map) the jaws still
/// open symmetrically about the grasp centre, just as wide as the object there (without
/// centring the opening is twice the farther side), and the grasp passes the pick criterion
/// against the true cup.
#[test]
fn test_pick_centres_the_jaws_on_a_partly_labelled_wall() {
    let mut scene = one_cup(0.035);
    let cup = scene.cylinders[0];
    let h = scene.affordance.height();
    let wrap = Affordance::WrapGrasp.id();
    let (x0, x1) = column_span(&scene, wrap);
    let cut = x0 + (x1 - x0) * 2 / 5;
    for y in 0..h {
        for x in x0..cut {
            if scene.affordance.get(y, x) == wrap {
                scene.affordance.set(y, x, 0);
            }
        }
    }
    let p = run(&scene, &scene.depth, true, None);
    let grasp = p.objects[0].pick.proposed().expect("a pick");
    assert!(
        (grasp.opening_needed_m - grasp.width_across_jaws_m).abs() < 1e-9,
        "opening {} vs width {}",
        grasp.opening_needed_m,
        grasp.width_across_jaws_m
    );
    assert!(
        grasp.width_across_jaws_m < 2.0 * cup.radius + 0.004,
        "width {} for a {} m cup",
        grasp.width_across_jaws_m,
        2.0 * cup.radius
    );
    let truth = true_cup(&scene);
    let check = pick_check(&grasp.pose.camera, &truth);
    assert!(check.success(), "{check:?}");
}

#[test]
fn test_support_grasp_centres_the_jaws_only_when_the_mean_would_need_more_than_the_stroke() {
    // An 82 mm cup; its base, as the depth shows it, fits the 85 mm stroke. With the left 40 % of its
    // support band unlabelled, the band's mean sits right of the axis and jaws centred on
    // it would need more than the stroke: they are centred on the base instead.
    let mut scene = one_cup(0.041);
    let cup = scene.cylinders[0];
    let h = scene.affordance.height();
    let support = Affordance::Support.id();
    let (x0, x1) = column_span(&scene, support);
    let whole = run(&scene, &scene.depth, true, None);
    let centred = whole.objects[0]
        .support_grasp
        .proposed()
        .expect("a support grasp");
    let cut = x0 + (x1 - x0) * 2 / 5;
    for y in 0..h {
        for x in x0..cut {
            if scene.affordance.get(y, x) == support {
                scene.affordance.set(y, x, 0);
            }
        }
    }
    let p = run(&scene, &scene.depth, true, None);
    let grasp = p.objects[0]
        .support_grasp
        .proposed()
        .expect("a support grasp");
    assert!(
        (grasp.opening_needed_m - grasp.width_across_jaws_m).abs() < 1e-9,
        "opening {} vs width {}",
        grasp.opening_needed_m,
        grasp.width_across_jaws_m
    );
    assert!(grasp.width_across_jaws_m < 2.0 * cup.radius + 0.004);
    // The whole band's mean is near the axis: that grasp needs no centring.
    assert!(centred.opening_needed_m < ProposalConfig::default().gripper.stroke_m - 0.005);
    // (Not asserted: that it then passes the pick criterion. The approach follows the
    // normal at the partial band's centre pixel, 5° off the axis here, so the visible
    // front half's extent across the jaws is not symmetric about the axis, and this
    // 82 mm cup, 3 mm short of the stroke, is then held 8 mm off centre.)
}

/// The support grasp is centred across the jaws on the cup's axis, estimated by its own
/// rim centre: with the left 40 % of a 50 mm cup's support band unlabelled (occluded, or
/// missed by a predicted map) and the band's normals all facing the camera (as smooth
/// predicted normals do; on a cylinder the true normal points at the axis from anywhere),
/// the band's mean lies right of the axis, and the jaws, closing symmetrically about the
/// grasp centre, would push the cup sideways. Without a visible
/// rim (no pour proposal) there is no axis estimate and the grasp stays at the band's mean.
#[test]
fn test_support_grasp_is_centred_on_the_rim_axis_when_its_band_is_partly_hidden() {
    let mut scene = one_cup(0.025);
    let (w, h) = (scene.affordance.width(), scene.affordance.height());
    let support = Affordance::Support.id();
    let (x0, x1) = column_span(&scene, support);
    let front_row = (0..h)
        .find(|&y| scene.affordance.get(y, (x0 + x1) / 2) == support)
        .unwrap();
    let front = scene.normals.pixel(front_row, (x0 + x1) / 2).to_vec();
    let cut = x0 + (x1 - x0) * 2 / 5;
    for y in 0..h {
        for x in x0..=x1 {
            if scene.affordance.get(y, x) == support {
                scene.normals.pixel_mut(y, x).copy_from_slice(&front);
                if x < cut {
                    scene.affordance.set(y, x, 0);
                }
            }
        }
    }
    let truth = true_cup(&scene);
    // The grasp centre's offset from the true axis along the jaws, m.
    let off_axis = |p: &FrameProposals| {
        let g = p.objects[0]
            .support_grasp
            .proposed()
            .expect("a support grasp");
        let t = truth.to_object(g.pose.camera.translation_m);
        let x = truth.dir_to_object(g.pose.camera.axis(0));
        (t[0] * x[0] + t[1] * x[1]).abs()
    };
    let with_rim = run(&scene, &scene.depth, true, None);
    assert!(with_rim.objects[0].pour.proposed().is_some());
    assert!(
        off_axis(&with_rim) < 0.002,
        "{} m off the axis",
        off_axis(&with_rim)
    );
    let grasp = with_rim.objects[0].support_grasp.proposed().unwrap();
    let check = pick_check(&grasp.pose.camera, &truth);
    assert!(check.success(), "{check:?}");
    let contain = Affordance::Contain.id();
    for i in 0..w * h {
        if scene.affordance.as_slice()[i] == contain {
            scene.affordance.set(i / w, i % w, 0);
        }
    }
    let without_rim = run(&scene, &scene.depth, true, None);
    assert!(without_rim.objects[0].pour.proposed().is_none());
    assert!(
        off_axis(&without_rim) > 0.005,
        "{} m off the axis",
        off_axis(&without_rim)
    );
}

/// A cup whose support band is not labelled (hidden behind a cup in front, or missed by a
/// predicted map) is held for stacking by its wall, as for pick, and still passes the pick
/// criterion; one whose wall cannot be grasped either keeps the support band's reason.
#[test]
fn test_held_grasp_falls_back_to_the_wall_when_the_support_band_is_not_seen() {
    let mut scene = one_cup(0.035);
    for a in scene.affordance.as_mut_slice() {
        if *a == Affordance::Support.id() {
            *a = 0;
        }
    }
    let p = run(&scene, &scene.depth, true, None);
    let held = p.objects[0].support_grasp.proposed().expect("a held grasp");
    let pick = p.objects[0].pick.proposed().expect("a pick");
    assert_eq!(held.region, Affordance::WrapGrasp);
    assert_eq!(held, pick);
    let truth = true_cup(&scene);
    let check = pick_check(&held.pose.camera, &truth);
    assert!(check.success(), "{check:?}");
    // No wall either: the support band's own reason.
    for a in scene.affordance.as_mut_slice() {
        if *a == Affordance::WrapGrasp.id() {
            *a = 0;
        }
    }
    let p = run(&scene, &scene.depth, true, None);
    assert_eq!(
        p.objects[0].support_grasp.reason(),
        Some(&NoProposal::NoRegion {
            region: Affordance::Support
        })
    );
}
