//! Label maps from the per-pixel records: instances, affordances, boundaries, normals and
//! ground-truth depth. The rules are written out in the crate documentation.

use crate::config::LabelConfig;
use crate::render::PixelRecord;
use crate::shape::Part;
use a4t_core::labels::{Affordance, Boundary};
use a4t_core::{DepthMap, ImageSize, LabelMap, NormalMap};

/// The label maps of one scene.
#[derive(Debug, Clone)]
pub struct Labels {
    /// Ground-truth depth (opaque twin), metres.
    pub gt_depth: DepthMap,
    /// Camera-frame unit normals facing the camera.
    pub normals: NormalMap,
    /// Instance ids.
    pub instances: LabelMap,
    /// Affordance ids.
    pub affordance: LabelMap,
    /// Boundary ids.
    pub boundary: LabelMap,
}

/// Affordance of a container pixel from the surface part its ray meets first and the
/// height `z` of that point in the container frame (`support_band`: see the crate docs).
pub fn affordance_of(part: Part, z: f64, support_band: f64) -> Affordance {
    match part {
        Part::InnerWall | Part::InnerFloor => Affordance::Contain,
        Part::Rim => Affordance::WrapGrasp,
        Part::OuterWall | Part::OuterBase => {
            if z <= support_band {
                Affordance::Support
            } else {
                Affordance::WrapGrasp
            }
        }
    }
}

/// Builds every label map. `support_bands[k]` is container k's support height.
pub fn make_labels(
    size: ImageSize,
    recs: &[PixelRecord],
    support_bands: &[f64],
    cfg: &LabelConfig,
) -> Labels {
    let (w, h) = (size.width, size.height);
    let gt_depth = DepthMap::try_new(size, recs.iter().map(|r| r.depth).collect())
        .expect("one record per pixel");
    let normals = NormalMap::try_new(size, recs.iter().flat_map(|r| r.normal).collect())
        .expect("one record per pixel");
    let instances = LabelMap::try_new(size, recs.iter().map(|r| r.instance).collect())
        .expect("one record per pixel");
    let affordance = LabelMap::try_new(
        size,
        recs.iter()
            .map(|r| match (r.instance, r.part) {
                (k @ 1.., Some(part)) => {
                    let band = support_bands.get(k as usize - 1).copied().unwrap_or(0.0);
                    affordance_of(part, r.local_z as f64, band).id()
                }
                _ => Affordance::Background.id(),
            })
            .collect(),
    )
    .expect("one record per pixel");

    // Raw boundary pixels, decided on the object side of each edge.
    let jump = cfg.occlusion_jump_m as f32;
    let mut contact = vec![false; w * h];
    let mut occlusion = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let p = &recs[i];
            if p.instance == 0 {
                continue;
            }
            let neighbours = [
                (x > 0).then(|| i - 1),
                (x + 1 < w).then(|| i + 1),
                (y > 0).then(|| i - w),
                (y + 1 < h).then(|| i + w),
            ];
            for q in neighbours.into_iter().flatten().map(|j| &recs[j]) {
                let dz = q.depth - p.depth;
                if q.instance != p.instance {
                    let touches_table = q.instance == 0
                        && q.on_table
                        && p.height as f64 <= cfg.contact_tolerance_m
                        && dz.abs() <= jump;
                    if touches_table {
                        contact[i] = true;
                    } else if dz > -jump {
                        // q is not in front of p: p is the near side of a mask edge.
                        occlusion[i] = true;
                    }
                } else if dz > jump {
                    // Depth discontinuity inside one object (the rim over the cavity).
                    occlusion[i] = true;
                }
            }
        }
    }
    let r = cfg.boundary_dilation_px as isize;
    let mut boundary = vec![Boundary::Background as u8; w * h];
    let paint = |src: &[bool], id: u8, onto_table_only: bool, out: &mut [u8]| {
        for y in 0..h as isize {
            for x in 0..w as isize {
                if !src[(y as usize) * w + x as usize] {
                    continue;
                }
                for dy in -r..=r {
                    for dx in -r..=r {
                        let (yy, xx) = (y + dy, x + dx);
                        if !size.contains(yy, xx) {
                            continue;
                        }
                        let j = yy as usize * w + xx as usize;
                        let ok = (dx == 0 && dy == 0)
                            || !onto_table_only
                            || (recs[j].instance == 0 && recs[j].on_table);
                        if ok {
                            out[j] = id;
                        }
                    }
                }
            }
        }
    };
    paint(&contact, Boundary::Contact as u8, true, &mut boundary);
    paint(&occlusion, Boundary::Occlusion as u8, false, &mut boundary);
    let boundary = LabelMap::try_new(size, boundary).expect("w*h labels");
    Labels {
        gt_depth,
        normals,
        instances,
        affordance,
        boundary,
    }
}

/// Pixels of an object (id > 0 in `ids`) within Chebyshev distance `band` of a pixel with a
/// different id: the "edge band" of DESIGN.md's sensor statistics.
pub fn edge_band(ids: &[u8], size: ImageSize, band: u32) -> Vec<bool> {
    let (w, h) = (size.width, size.height);
    // dist[i] = Chebyshev distance to the nearest pixel with another id, capped at band+1.
    let cap = band as u16 + 1;
    let mut dist = vec![cap; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if ids[i] == 0 {
                continue;
            }
            let differs = |j: usize| ids[j] != ids[i];
            let mut edge = false;
            for dy in -1isize..=1 {
                for dx in -1isize..=1 {
                    let (yy, xx) = (y as isize + dy, x as isize + dx);
                    if size.contains(yy, xx) && differs(yy as usize * w + xx as usize) {
                        edge = true;
                    }
                }
            }
            if edge {
                dist[i] = 1;
            }
        }
    }
    // Grow inwards one ring per pass.
    for d in 1..band as u16 {
        let prev = dist.clone();
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                if ids[i] == 0 || prev[i] <= d {
                    continue;
                }
                'n: for dy in -1isize..=1 {
                    for dx in -1isize..=1 {
                        let (yy, xx) = (y as isize + dy, x as isize + dx);
                        if size.contains(yy, xx) {
                            let j = yy as usize * w + xx as usize;
                            if ids[j] == ids[i] && prev[j] == d {
                                dist[i] = d + 1;
                                break 'n;
                            }
                        }
                    }
                }
            }
        }
    }
    ids.iter()
        .zip(&dist)
        .map(|(&id, &d)| id > 0 && d <= band as u16)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_edge_band_of_a_square() {
        // 12x12 object in a 20x20 image: band 2 = the two outer rings = 144 − 64 pixels.
        let size = ImageSize::new(20, 20);
        let ids: Vec<u8> = (0..400)
            .map(|i| {
                let (y, x) = (i / 20, i % 20);
                ((4..16).contains(&y) && (4..16).contains(&x)) as u8
            })
            .collect();
        let band = edge_band(&ids, size, 2);
        assert_eq!(band.iter().filter(|b| **b).count(), 144 - 64);
        assert!(band[4 * 20 + 4] && band[5 * 20 + 5] && !band[6 * 20 + 6]);
    }

    #[test]
    fn test_affordance_rule() {
        assert_eq!(
            affordance_of(Part::InnerFloor, 0.01, 0.02),
            Affordance::Contain
        );
        assert_eq!(
            affordance_of(Part::OuterWall, 0.01, 0.02),
            Affordance::Support
        );
        assert_eq!(
            affordance_of(Part::OuterWall, 0.03, 0.02),
            Affordance::WrapGrasp
        );
        assert_eq!(affordance_of(Part::Rim, 0.1, 0.02), Affordance::WrapGrasp);
    }
}
