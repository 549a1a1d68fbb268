//! The region logic of the multi-step reconstruction: which affordance regions an object
//! has, which of them touch a contact edge, which pairs share an edge and whether that
//! edge is depth-continuous, and from that the order of the steps.
//!
//! A4T (Jiang et al., RA-L 2022, Sec. III-C; DESIGN.md "Multi-step reconstruction"):
//! regions with contact edges on their border are solved first from the surrounding
//! opaque depth; then each unsolved neighbour of a solved region is solved, by global
//! optimisation across a depth-continuous edge (wrap-grasp ↔ support), or through a
//! rim plane across a depth-discontinuous one (wrap-grasp ↔ contain). Nothing here is
//! hard-coded per class: contact comes from the boundary map's contact-edge label and
//! continuity from its occlusion-boundary label along the shared edge, so the same code
//! orders any label layout (and later, network predictions).

use a4t_core::labels::{Affordance, Boundary};
use a4t_core::{ImageSize, LabelMap};

/// Knobs of the region analysis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionParams {
    /// A region pixel counts as touching a contact edge when a contact-edge label lies
    /// within this Chebyshev distance (the label may sit on either side of the mask edge).
    pub contact_radius_px: usize,
    /// A region needs at least this many contact pixels to count as "has a contact edge"
    /// (a stray label pixel at a junction should not reorder the steps).
    pub min_contact_px: usize,
    /// A shared edge is depth-discontinuous when more than this fraction of its pixel
    /// pairs has an occlusion-boundary label within `occlusion_radius_px`.
    pub discontinuous_fraction: f64,
    /// Chebyshev radius around a pixel pair searched for an occlusion-boundary label
    /// (0: only the pair's own two pixels — the silhouette's occlusion labels then do
    /// not leak into a continuous junction that ends at the silhouette).
    pub occlusion_radius_px: usize,
    /// Regions smaller than this are ignored for ordering (their pixels are solved in the
    /// final fill step) — label noise, not surfaces.
    pub min_region_px: usize,
    /// Solve the contact regions together with every region joined to them by
    /// depth-continuous edges in the first step, instead of one continuous propagation
    /// step per region (DESIGN.md's literal order). The joint solve sees the same
    /// observations with better conditioning: on the analytic box scene of
    /// `tests/multistep_box_scene.rs` the support band is pinned through the wall too.
    pub merge_continuous: bool,
    /// A rim plane is fitted only into a contain region (DESIGN.md step 3: the
    /// discontinuous edge is the rim, wrap-grasp ↔ contain). An edge between two other
    /// regions that the labels call discontinuous (a wrap-grasp band and its support seen
    /// on either side of a cup in front, their few shared pairs labelled with the
    /// occluder's edge) is a wall, not a rim: its neighbour is propagated into, links
    /// across the occlusion labels cut, as a continuous one. Off: every discontinuous
    /// edge gets a rim plane (a horizontal plane through the base, met by the rays of a
    /// vertical wall's boundary, put a wall 9 cm deep).
    pub rim_plane_into_contain_only: bool,
}

impl Default for RegionParams {
    /// Tuned for oracle labels at 256x144–640x360, where ClearGrasp-style boundaries are
    /// a few pixels wide.
    fn default() -> Self {
        Self {
            contact_radius_px: 1,
            min_contact_px: 3,
            discontinuous_fraction: 0.5,
            occlusion_radius_px: 0,
            min_region_px: 4,
            merge_continuous: true,
            rim_plane_into_contain_only: true,
        }
    }
}

/// Whether depth is continuous across an edge between two regions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Continuity {
    /// The surfaces meet (wrap-grasp ↔ support): propagate by global optimisation.
    Continuous,
    /// A depth jump (the rim, wrap-grasp ↔ contain): propagate through a plane.
    Discontinuous,
}

/// One affordance region of an object (all its pixels of one class).
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    /// The class.
    pub affordance: Affordance,
    /// Linear pixel indices (row-major in the analysed image).
    pub pixels: Vec<usize>,
    /// How many of its pixels lie within `contact_radius_px` of a contact-edge label.
    pub contact_px: usize,
}

/// An edge shared by two regions.
#[derive(Debug, Clone, PartialEq)]
pub struct RegionEdge {
    /// Index of one region in [`RegionGraph::regions`] (the smaller index).
    pub a: usize,
    /// Index of the other region.
    pub b: usize,
    /// Number of 4-neighbour pixel pairs across the edge.
    pub pairs: usize,
    /// How many of them are near an occlusion-boundary label.
    pub occlusion_pairs: usize,
    /// The verdict from `occlusion_pairs / pairs`.
    pub continuity: Continuity,
}

/// The regions of one object and how they touch.
#[derive(Debug, Clone, PartialEq)]
pub struct RegionGraph {
    /// Size of the analysed image (the object's crop).
    pub size: ImageSize,
    /// Regions in class-id order (contain, wrap-grasp, support), only non-empty ones.
    pub regions: Vec<Region>,
    /// Edges between regions, sorted by `(a, b)`.
    pub edges: Vec<RegionEdge>,
}

/// Chebyshev-radius search for `label` around `(y, x)`.
fn label_near(map: &LabelMap, y: usize, x: usize, r: usize, label: u8) -> bool {
    let (h, w) = (map.height(), map.width());
    let (y0, y1) = (y.saturating_sub(r), (y + r).min(h - 1));
    let (x0, x1) = (x.saturating_sub(r), (x + r).min(w - 1));
    (y0..=y1).any(|yy| (x0..=x1).any(|xx| map.get(yy, xx) == label))
}

impl RegionGraph {
    /// Builds the graph from an object mask (non-zero = the object), its affordance ids and
    /// the boundary map (0/1/2), all of one size. Object pixels labelled background or
    /// with an unknown id belong to no region. Returns `None` on mismatched sizes.
    pub fn build(
        object_mask: &LabelMap,
        affordance: &LabelMap,
        boundary: &LabelMap,
        params: &RegionParams,
    ) -> Option<Self> {
        let size = object_mask.size();
        if affordance.size() != size || boundary.size() != size || size.area() == 0 {
            return None;
        }
        // Region label per pixel: index into `regions`, or usize::MAX for none.
        let mut class_to_region = [usize::MAX; 4];
        let mut regions: Vec<Region> = Vec::new();
        for aff in Affordance::FOREGROUND {
            let pixels: Vec<usize> = (0..size.area())
                .filter(|&i| object_mask.as_slice()[i] != 0 && affordance.as_slice()[i] == aff.id())
                .collect();
            if pixels.is_empty() {
                continue;
            }
            let contact_px = pixels
                .iter()
                .filter(|&&i| {
                    label_near(
                        boundary,
                        i / size.width,
                        i % size.width,
                        params.contact_radius_px,
                        Boundary::Contact as u8,
                    )
                })
                .count();
            class_to_region[aff.id() as usize] = regions.len();
            regions.push(Region {
                affordance: aff,
                pixels,
                contact_px,
            });
        }
        let region_of = |i: usize| -> Option<usize> {
            if object_mask.as_slice()[i] == 0 {
                return None;
            }
            let c = affordance.as_slice()[i] as usize;
            class_to_region.get(c).copied().filter(|&r| r != usize::MAX)
        };
        // Count pixel pairs (right and down neighbours: each unordered pair once).
        let n = regions.len();
        let mut pairs = vec![0usize; n * n];
        let mut occ = vec![0usize; n * n];
        for y in 0..size.height {
            for x in 0..size.width {
                let i = size.index(y, x);
                let Some(ra) = region_of(i) else { continue };
                for (yy, xx) in [(y, x + 1), (y + 1, x)] {
                    if yy >= size.height || xx >= size.width {
                        continue;
                    }
                    let Some(rb) = region_of(size.index(yy, xx)) else {
                        continue;
                    };
                    if ra == rb {
                        continue;
                    }
                    let (lo, hi) = (ra.min(rb), ra.max(rb));
                    pairs[lo * n + hi] += 1;
                    let r = params.occlusion_radius_px;
                    let o = Boundary::Occlusion as u8;
                    if label_near(boundary, y, x, r, o) || label_near(boundary, yy, xx, r, o) {
                        occ[lo * n + hi] += 1;
                    }
                }
            }
        }
        let mut edges = Vec::new();
        for a in 0..n {
            for b in a + 1..n {
                let p = pairs[a * n + b];
                if p == 0 {
                    continue;
                }
                let o = occ[a * n + b];
                let continuity = if o as f64 > params.discontinuous_fraction * p as f64 {
                    Continuity::Discontinuous
                } else {
                    Continuity::Continuous
                };
                edges.push(RegionEdge {
                    a,
                    b,
                    pairs: p,
                    occlusion_pairs: o,
                    continuity,
                });
            }
        }
        Some(Self {
            size,
            regions,
            edges,
        })
    }

    /// The region of class `aff`, if the object has one.
    pub fn region(&self, aff: Affordance) -> Option<usize> {
        self.regions.iter().position(|r| r.affordance == aff)
    }

    /// The edge between regions `a` and `b`, if they touch.
    pub fn edge(&self, a: usize, b: usize) -> Option<&RegionEdge> {
        let (lo, hi) = (a.min(b), a.max(b));
        self.edges.iter().find(|e| e.a == lo && e.b == hi)
    }

    /// Regions with a contact edge on their border (enough contact pixels).
    pub fn contact_regions(&self, params: &RegionParams) -> Vec<usize> {
        (0..self.regions.len())
            .filter(|&r| {
                self.regions[r].pixels.len() >= params.min_region_px
                    && self.regions[r].contact_px >= params.min_contact_px
            })
            .collect()
    }
}

/// What a step does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StepKind {
    /// Global optimisation of the regions touching contact edges, observed through the
    /// surrounding opaque depth (A4T step 2).
    ContactSolve,
    /// Global optimisation of a region with its solved, depth-continuous neighbours as
    /// observation (A4T step 3, continuous case).
    ContinuousPropagation,
    /// Rim plane fitted to the solved neighbour's edge points, intersected with the rays
    /// of the target's other boundary pixels, then global optimisation (A4T step 3,
    /// discontinuous case).
    RimPlane,
    /// One global optimisation of the whole object from the surrounding depth: the
    /// one-step method, used when the object has no depth-discontinuous edge or no
    /// contact edge (A4T: "objects without contain degenerate to the one-step method").
    OneStep,
    /// Regions not reachable from any solved region (or too small to order), solved
    /// last from everything known so far.
    Fill,
}

/// One planned step: what to solve and from which solved regions.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedStep {
    /// What the step does.
    pub kind: StepKind,
    /// Regions solved by this step (indices into [`RegionGraph::regions`]); empty for a
    /// step over the whole object.
    pub targets: Vec<usize>,
    /// Already solved regions it propagates from (empty for the first step).
    pub sources: Vec<usize>,
}

/// Orders the steps from the graph (see the module doc): contact regions first; then,
/// repeatedly, every unsolved region with a continuous edge to a solved one (one step
/// each, largest shared edge first), and only when there is none, the region with a
/// discontinuous edge to a solved one that shares the longest edge with them.
/// Degenerate cases: no discontinuous edge anywhere, or no region touching a contact
/// edge → one [`StepKind::OneStep`]. Unreachable or tiny regions → a final
/// [`StepKind::Fill`].
pub fn plan_steps(graph: &RegionGraph, params: &RegionParams) -> Vec<PlannedStep> {
    let n = graph.regions.len();
    if n == 0 {
        return Vec::new();
    }
    let contact = graph.contact_regions(params);
    let any_discontinuous = graph
        .edges
        .iter()
        .any(|e| e.continuity == Continuity::Discontinuous);
    if contact.is_empty() || !any_discontinuous {
        return vec![PlannedStep {
            kind: StepKind::OneStep,
            targets: (0..n).collect(),
            sources: Vec::new(),
        }];
    }
    let orderable = |r: usize| graph.regions[r].pixels.len() >= params.min_region_px;
    let mut solved = vec![false; n];
    for &r in &contact {
        solved[r] = true;
    }
    let mut first = contact.clone();
    if params.merge_continuous {
        // Closure of the contact regions over depth-continuous edges.
        let mut i = 0;
        while i < first.len() {
            let r = first[i];
            for e in graph
                .edges
                .iter()
                .filter(|e| e.continuity == Continuity::Continuous)
            {
                let other = if e.a == r {
                    e.b
                } else if e.b == r {
                    e.a
                } else {
                    continue;
                };
                if !solved[other] && orderable(other) {
                    solved[other] = true;
                    first.push(other);
                }
            }
            i += 1;
        }
        first.sort_unstable();
    }
    let mut steps = vec![PlannedStep {
        kind: StepKind::ContactSolve,
        targets: first,
        sources: Vec::new(),
    }];
    // How the plan treats an edge into region `r` (see `rim_plane_into_contain_only`).
    let continuity = |r: usize, e: &RegionEdge| {
        if params.rim_plane_into_contain_only && graph.regions[r].affordance != Affordance::Contain
        {
            Continuity::Continuous
        } else {
            e.continuity
        }
    };
    loop {
        // Candidates: (kind priority, −shared pairs, region) so the sort picks continuous
        // first, then the longest shared edge, then the lowest index (deterministic).
        let mut best: Option<(u8, std::cmp::Reverse<usize>, usize, Vec<usize>)> = None;
        for r in (0..n).filter(|&r| !solved[r] && orderable(r)) {
            for want in [Continuity::Continuous, Continuity::Discontinuous] {
                let sources: Vec<usize> = (0..n)
                    .filter(|&s| solved[s])
                    .filter(|&s| graph.edge(r, s).is_some_and(|e| continuity(r, e) == want))
                    .collect();
                if sources.is_empty() {
                    continue;
                }
                let shared: usize = sources
                    .iter()
                    .filter_map(|&s| graph.edge(r, s))
                    .map(|e| e.pairs)
                    .sum();
                let prio = u8::from(want == Continuity::Discontinuous);
                let key = (prio, std::cmp::Reverse(shared), r, sources);
                if best
                    .as_ref()
                    .is_none_or(|b| (key.0, key.1, key.2) < (b.0, b.1, b.2))
                {
                    best = Some(key);
                }
                break; // a continuous edge beats a discontinuous one for this region
            }
        }
        let Some((prio, _, r, sources)) = best else {
            break;
        };
        solved[r] = true;
        steps.push(PlannedStep {
            kind: if prio == 0 {
                StepKind::ContinuousPropagation
            } else {
                StepKind::RimPlane
            },
            targets: vec![r],
            sources,
        });
    }
    let rest: Vec<usize> = (0..n).filter(|&r| !solved[r]).collect();
    if !rest.is_empty() {
        steps.push(PlannedStep {
            kind: StepKind::Fill,
            targets: rest,
            sources: (0..n).filter(|&r| solved[r]).collect(),
        });
    }
    steps
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A label map from rows of characters: `.` background, `c` contain, `w` wrap-grasp,
    /// `s` support (affordance), or `.`/`o`/`e` for boundary (none, occlusion, contact).
    fn labels(rows: &[&str]) -> LabelMap {
        let h = rows.len();
        let w = rows[0].len();
        LabelMap::from_fn(ImageSize::new(w, h), |y, x| {
            [match rows[y].as_bytes()[x] {
                b'c' => 1,
                b'w' => 2,
                b's' => 3,
                b'o' => 1,
                b'e' => 2,
                _ => 0,
            }]
        })
    }

    fn mask_of(aff: &LabelMap) -> LabelMap {
        aff.map(|v| [u8::from(v[0] != 0)])
    }

    /// A cup seen from above: contain (the opening) on top of the wrap-grasp wall, the
    /// support base at the bottom on the table. Rim = occlusion boundary, base = contact.
    fn cup() -> (LabelMap, LabelMap) {
        let aff = labels(&[
            "..........",
            "..cccccc..",
            "..cccccc..",
            "..wwwwww..",
            "..wwwwww..",
            "..wwwwww..",
            "..ssssss..",
            "..ssssss..",
            "..........",
        ]);
        let bnd = labels(&[
            "..oooooo..",
            ".o......o.",
            ".o......o.",
            ".oooooooo.",
            ".o......o.",
            ".o......o.",
            ".o......o.",
            ".o......o.",
            "..eeeeee..",
        ]);
        (aff, bnd)
    }

    #[test]
    fn test_adjacency_and_continuity_of_cup() {
        let (aff, bnd) = cup();
        let g = RegionGraph::build(&mask_of(&aff), &aff, &bnd, &RegionParams::default()).unwrap();
        assert_eq!(g.regions.len(), 3);
        let (c, w, s) = (
            g.region(Affordance::Contain).unwrap(),
            g.region(Affordance::WrapGrasp).unwrap(),
            g.region(Affordance::Support).unwrap(),
        );
        assert_eq!(g.regions[c].pixels.len(), 12);
        // contain–wrap: 6 vertical pairs, all on the occlusion row → rim, discontinuous.
        let cw = g.edge(c, w).unwrap();
        assert_eq!((cw.pairs, cw.occlusion_pairs), (6, 6));
        assert_eq!(cw.continuity, Continuity::Discontinuous);
        // wrap–support: 6 pairs, none on an occlusion label (the silhouette's labels at
        // x = 1, 8 are outside the pairs) → continuous.
        let ws = g.edge(w, s).unwrap();
        assert_eq!((ws.pairs, ws.occlusion_pairs), (6, 0));
        assert_eq!(ws.continuity, Continuity::Continuous);
        assert!(g.edge(c, s).is_none());
    }

    #[test]
    fn test_contact_detection() {
        let (aff, bnd) = cup();
        let p = RegionParams::default();
        let g = RegionGraph::build(&mask_of(&aff), &aff, &bnd, &p).unwrap();
        let s = g.region(Affordance::Support).unwrap();
        // Row 7 of the support touches the contact row 8: all 6 pixels.
        assert_eq!(g.regions[s].contact_px, 6);
        assert_eq!(g.contact_regions(&p), vec![s]);
    }

    #[test]
    fn test_order_support_then_wrap_then_rim() {
        let (aff, bnd) = cup();
        let p = RegionParams {
            merge_continuous: false,
            ..RegionParams::default()
        };
        let g = RegionGraph::build(&mask_of(&aff), &aff, &bnd, &p).unwrap();
        let steps = plan_steps(&g, &p);
        let kinds: Vec<_> = steps.iter().map(|s| s.kind).collect();
        assert_eq!(
            kinds,
            [
                StepKind::ContactSolve,
                StepKind::ContinuousPropagation,
                StepKind::RimPlane
            ]
        );
        let aff_of = |r: usize| g.regions[r].affordance;
        assert_eq!(aff_of(steps[0].targets[0]), Affordance::Support);
        assert_eq!(aff_of(steps[1].targets[0]), Affordance::WrapGrasp);
        assert_eq!(aff_of(steps[2].targets[0]), Affordance::Contain);
        assert_eq!(aff_of(steps[2].sources[0]), Affordance::WrapGrasp);
    }

    #[test]
    fn test_merged_order_solves_base_and_wall_together() {
        let (aff, bnd) = cup();
        let p = RegionParams::default();
        let g = RegionGraph::build(&mask_of(&aff), &aff, &bnd, &p).unwrap();
        let steps = plan_steps(&g, &p);
        let (c, w, s) = (
            g.region(Affordance::Contain).unwrap(),
            g.region(Affordance::WrapGrasp).unwrap(),
            g.region(Affordance::Support).unwrap(),
        );
        assert_eq!(steps.len(), 2);
        assert_eq!(steps[0].kind, StepKind::ContactSolve);
        let mut first = vec![w, s];
        first.sort_unstable();
        assert_eq!(steps[0].targets, first);
        assert_eq!(steps[1].kind, StepKind::RimPlane);
        assert_eq!(
            (steps[1].targets.as_slice(), steps[1].sources.as_slice()),
            ([c].as_slice(), [w].as_slice())
        );
    }

    #[test]
    fn test_order_follows_labels_not_classes() {
        // Swap the roles: the contact edge under the contain region and the rim between
        // support and wrap-grasp. The order must follow the labels.
        let aff = labels(&["wwww", "wwww", "ssss", "cccc", "cccc", "...."]);
        let bnd = labels(&["....", "....", "oooo", "....", "....", "eeee"]);
        let order = |p: &RegionParams| {
            let g = RegionGraph::build(&mask_of(&aff), &aff, &bnd, p).unwrap();
            plan_steps(&g, p)
                .iter()
                .map(|s| (s.kind, g.regions[s.targets[0]].affordance))
                .collect::<Vec<_>>()
        };
        // c–s pairs at rows 2/3: row 2 is occlusion → discontinuous; s–w rows 1/2:
        // row 2 too → discontinuous as well. Contact under contain → contain first.
        let labels_only = order(&RegionParams {
            rim_plane_into_contain_only: false,
            ..RegionParams::default()
        });
        assert_eq!(
            labels_only[0],
            (StepKind::ContactSolve, Affordance::Contain)
        );
        assert_eq!(labels_only[1], (StepKind::RimPlane, Affordance::Support));
        assert_eq!(labels_only[2], (StepKind::RimPlane, Affordance::WrapGrasp));
        // By default a rim plane goes only into a contain region: the same order, the
        // other regions propagated into.
        let default = order(&RegionParams::default());
        assert_eq!(default[0], (StepKind::ContactSolve, Affordance::Contain));
        assert_eq!(
            default[1],
            (StepKind::ContinuousPropagation, Affordance::Support)
        );
        assert_eq!(
            default[2],
            (StepKind::ContinuousPropagation, Affordance::WrapGrasp)
        );
    }

    #[test]
    fn test_a_wall_seen_on_both_sides_of_an_occluder_is_propagated_not_rim_planed() {
        // Support (contact below) and wrap-grasp meet only in occlusion-labelled pairs (a
        // cup in front crosses the junction); contain above the wrap-grasp across the rim.
        let aff = labels(&["cccc", "cccc", "wwww", "wwww", "ssss", "ssss", "...."]);
        let bnd = labels(&["....", "....", "oooo", "....", "oooo", "....", "eeee"]);
        let p = RegionParams::default();
        let g = RegionGraph::build(&mask_of(&aff), &aff, &bnd, &p).unwrap();
        let kinds: Vec<_> = plan_steps(&g, &p)
            .iter()
            .map(|s| (s.kind, g.regions[s.targets[0]].affordance))
            .collect();
        assert_eq!(
            kinds,
            vec![
                (StepKind::ContactSolve, Affordance::Support),
                (StepKind::ContinuousPropagation, Affordance::WrapGrasp),
                (StepKind::RimPlane, Affordance::Contain),
            ]
        );
    }

    #[test]
    fn test_without_contain_degenerates_to_one_step() {
        let aff = labels(&[".wwww.", ".wwww.", ".ssss.", "......"]);
        let bnd = labels(&["o....o", "o....o", "o....o", ".eeee."]);
        let p = RegionParams::default();
        let g = RegionGraph::build(&mask_of(&aff), &aff, &bnd, &p).unwrap();
        let steps = plan_steps(&g, &p);
        assert_eq!(steps.len(), 1);
        assert_eq!(steps[0].kind, StepKind::OneStep);
        assert_eq!(steps[0].targets.len(), 2);
    }

    #[test]
    fn test_no_contact_edge_degenerates_to_one_step() {
        let (aff, bnd) = cup();
        let bnd = bnd.map(|v| [if v[0] == 2 { 0 } else { v[0] }]);
        let p = RegionParams::default();
        let g = RegionGraph::build(&mask_of(&aff), &aff, &bnd, &p).unwrap();
        let steps = plan_steps(&g, &p);
        assert_eq!(steps.len(), 1);
        assert_eq!(steps[0].kind, StepKind::OneStep);
    }

    #[test]
    fn test_unreachable_region_is_filled_last() {
        // A contain island touching neither the wall nor the base.
        let aff = labels(&["ww.cc", "ww.cc", "ss...", "....."]);
        let bnd = labels(&[".....", ".....", ".....", "ee..."]);
        let p = RegionParams {
            min_contact_px: 1,
            min_region_px: 1,
            ..RegionParams::default()
        };
        let mask = mask_of(&aff);
        let g = RegionGraph::build(&mask, &aff, &bnd, &p).unwrap();
        // w–s is continuous and nothing else touches: no discontinuous edge → one step.
        assert_eq!(plan_steps(&g, &p)[0].kind, StepKind::OneStep);
        // Mark the w–s edge as occlusion: now there is a discontinuous edge to follow and
        // the island is reached by nothing → filled last.
        let bnd2 = labels(&[".....", "oo...", ".....", "ee..."]);
        let g2 = RegionGraph::build(&mask, &aff, &bnd2, &p).unwrap();
        let steps = plan_steps(&g2, &p);
        let last = steps.last().unwrap();
        assert_eq!(last.kind, StepKind::Fill);
        assert_eq!(g2.regions[last.targets[0]].affordance, Affordance::Contain);
    }

    #[test]
    fn test_mismatched_sizes_rejected() {
        let (aff, bnd) = cup();
        let small = labels(&["..", ".."]);
        assert!(RegionGraph::build(&small, &aff, &bnd, &RegionParams::default()).is_none());
    }

    #[test]
    fn test_empty_object_plans_nothing() {
        let (aff, bnd) = cup();
        let empty = aff.map(|_| [0u8]);
        let p = RegionParams::default();
        let g = RegionGraph::build(&empty, &aff, &bnd, &p).unwrap();
        assert!(g.regions.is_empty());
        assert!(plan_steps(&g, &p).is_empty());
    }
}
