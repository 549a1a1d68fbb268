//! Manual diagnostics on a generated dataset (ignored; `A4T_DEBUG_DS=DIR cargo test
//! --release -p a4t_depth --test multistep_debug -- --ignored --nocapture`): per scene,
//! object and region, the RMSE and missing pixels of a4t and of the ClearGrasp-style solve.

use a4t_depth::baselines::Method;
use a4t_depth::multistep::{
    MultistepParams, SceneEvidence, boundary_weight_from_labels, reconstruct_scene,
};
use a4t_io::dataset::{Dataset, Split};

#[test]
#[ignore]
fn debug_dataset() {
    let Ok(dir) = std::env::var("A4T_DEBUG_DS") else {
        return;
    };
    let ds = Dataset::open(std::path::Path::new(&dir)).unwrap();
    let params = MultistepParams::default();
    for id in ds.ids(Split::Test) {
        let s = ds.load(id).unwrap();
        let w = boundary_weight_from_labels(&s.boundary);
        let ev = SceneEvidence {
            intrinsics: &s.intrinsics,
            raw_depth: &s.raw_depth,
            instances: &s.instances,
            affordance: &s.affordance,
            boundary: &s.boundary,
            normals: &s.normals,
            boundary_weight: Some(&w),
        };
        let cg = Method::ClearGrasp.run(&ev, &params).unwrap();
        let r = reconstruct_scene(&ev, &params).unwrap();
        for t in &r.traces {
            let k = t.instance_id;
            let kinds: Vec<String> = t
                .steps
                .iter()
                .map(|s| {
                    format!(
                        "{:?}{:?}<-{:?} obs{} note{:?}",
                        s.kind, s.targets, s.sources, s.plane_observations, s.note
                    )
                })
                .collect();
            eprintln!("scene {id} obj {k}: {}", kinds.join(" | "));
            for aff in 1..=3u8 {
                let (mut se_a, mut se_c, mut n, mut miss_a, mut miss_c) =
                    (0.0f64, 0.0f64, 0usize, 0, 0);
                for p in 0..s.gt_depth.as_slice().len() {
                    if s.instances.as_slice()[p] != k || s.affordance.as_slice()[p] != aff {
                        continue;
                    }
                    let g = s.gt_depth.as_slice()[p] as f64;
                    if !a4t_core::image::is_valid_depth(g as f32) {
                        continue;
                    }
                    let a = r.depth.as_slice()[p] as f64;
                    let c = cg.as_slice()[p] as f64;
                    if a <= 0.0 {
                        miss_a += 1;
                    }
                    if c <= 0.0 {
                        miss_c += 1;
                    }
                    se_a += (a - g).powi(2);
                    se_c += (c - g).powi(2);
                    n += 1;
                }
                if n > 0 {
                    eprintln!(
                        "   aff {aff}: n {n:5} a4t {:.4} (miss {miss_a}) cg {:.4} (miss {miss_c})",
                        (se_a / n as f64).sqrt(),
                        (se_c / n as f64).sqrt()
                    );
                }
            }
        }
    }
}

/// Error map (every 2nd pixel) of one object: `A4T_DEBUG_DS=DIR A4T_DEBUG_SCENE=24
/// A4T_DEBUG_OBJECT=2`; `.` background, `0` < 5 mm, `+`/`-` < 5 cm, `#`/`=` beyond.
#[test]
#[ignore]
fn debug_error_map() {
    let (Ok(dir), Ok(scene), Ok(obj)) = (
        std::env::var("A4T_DEBUG_DS"),
        std::env::var("A4T_DEBUG_SCENE"),
        std::env::var("A4T_DEBUG_OBJECT"),
    ) else {
        return;
    };
    let ds = Dataset::open(std::path::Path::new(&dir)).unwrap();
    let id = a4t_io::dataset::SceneId(scene.parse().unwrap());
    let k: u8 = obj.parse().unwrap();
    let s = ds.load(id).unwrap();
    let w = boundary_weight_from_labels(&s.boundary);
    let ev = SceneEvidence {
        intrinsics: &s.intrinsics,
        raw_depth: &s.raw_depth,
        instances: &s.instances,
        affordance: &s.affordance,
        boundary: &s.boundary,
        normals: &s.normals,
        boundary_weight: Some(&w),
    };
    let r = reconstruct_scene(&ev, &MultistepParams::default()).unwrap();
    let t = r.traces.iter().find(|t| t.instance_id == k).unwrap();
    let win = t.window;
    for y in (0..win.size.height).step_by(2) {
        let mut line = String::new();
        for x in (0..win.size.width).step_by(2) {
            let (fy, fx) = (y + win.y0, x + win.x0);
            if s.instances.get(fy, fx) != k {
                line.push(if s.instances.get(fy, fx) != 0 {
                    ':'
                } else {
                    '.'
                });
                continue;
            }
            let e = r.depth.get(fy, fx) - s.gt_depth.get(fy, fx);
            let b = s.boundary.get(fy, fx);
            line.push(match (e.abs() < 0.005, e.abs() < 0.05, e > 0.0) {
                (true, _, _) => {
                    if b == 1 {
                        'o'
                    } else {
                        ['0', 'c', 'w', 's'][s.affordance.get(fy, fx) as usize]
                    }
                }
                (false, true, true) => '+',
                (false, true, false) => '-',
                (false, false, true) => '#',
                (false, false, false) => '=',
            });
        }
        let mut lab = String::new();
        for x in 0..win.size.width {
            let (fy, fx) = (y + win.y0, x + win.x0);
            let b = s.boundary.get(fy, fx);
            lab.push(if s.instances.get(fy, fx) != k {
                ['.', 'O', 'E'][b as usize]
            } else if b == 1 {
                ['?', 'C', 'W', 'S'][s.affordance.get(fy, fx) as usize]
            } else {
                ['?', 'c', 'w', 's'][s.affordance.get(fy, fx) as usize]
            });
        }
        eprintln!("{line}   {lab}");
    }
}
