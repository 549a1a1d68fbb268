//! Affordance-guided multi-step depth reconstruction, per object instance.
//!
//! A4T (Jiang, Cao, Do, Luo, "A4T: Hierarchical Affordance Detection for Transparent
//! Objects Depth Reconstruction and Manipulation", IEEE RA-L 2022, Sec. III-C; DESIGN.md
//! "Multi-step reconstruction"):
//!
//! 1. crop the frame to the instance box plus a margin and drop the depth of every
//!    transparent pixel (the sensor's depth there is unreliable);
//! 2. solve the affordance regions with contact edges on their border first (normally
//!    support and wrap-grasp), observed through the surrounding opaque depth;
//! 3. across each edge between a solved region and an unsolved neighbour: if the edge is
//!    depth-continuous, solve the neighbour with the solved depth as observation; if it is
//!    depth-discontinuous (the rim), fit a plane to the solved rim points (table-parallel
//!    when the table's normal is known: DESIGN.md "RANSAC plane fitting"), intersect the
//!    camera rays of the neighbour's other boundary pixels with it and use those depths as
//!    the neighbour's observation;
//! 4. paste every object back. An object without a depth-discontinuous edge (no contain
//!    region) degenerates to one global optimisation: the one-step method.
//!
//! The order of the steps comes from the label maps ([`regions::plan_steps`]), every step's
//! intermediate depth is kept in a [`ReconstructionTrace`], and [`panel`] draws it.
//!
//! Every solve is the depth2depth energy of [`crate::solver`] in masked mode: the step's
//! target pixels are unknowns, known pixels are pinned, pixels without depth take no part.
//! Where this departs from DESIGN.md's literal recipe, and why (each measured with
//! `a4t eval depth`, see the crate README / report):
//!
//! - **Occlusion links cut.** Links between a target pixel and a pixel across an
//!   occlusion boundary (either labelled occlusion) are cut by leaving that pixel out of
//!   the step: the depth jumps there, so the link can only pull the object onto the
//!   surface behind it (ClearGrasp damps the same links with B = (1 − P_occ)³).
//! - **Continuous regions solved together.** The first step solves the contact regions
//!   with every region joined to them by continuous edges
//!   ([`regions::RegionParams::merge_continuous`]); the literal one-region-per-step order
//!   is available.
//! - **Sensor holes around the object are unknowns** of every step, as in a whole-image
//!   solve, so that a contact edge next to a dropout is still anchored by the table.
//! - **Rim depth at the pixel edge.** Rim points and the target's plane observations sit
//!   where the rim is, on the edge between the two pixels, and are carried to the pixel
//!   centre along that pixel's tangent plane (its normal) instead of intersecting the
//!   pixel-centre ray with the plane (a few mm on steep walls).
//! - **Near and far rim told apart by the plane.** A target boundary pair is on the near
//!   rim (its target pixel sees the inside, not the rim) when stepping out of the target
//!   brings the rim plane nearer the camera; the far rim and the sides get plane depths.
//!   Only when the plane shows no slope do the occlusion labels decide.
//! - **Fallback attempts per step.** Pixels the cut solve leaves unanchored are retried
//!   with the object's own raw depth as a weak anchor (only readings well in front of the
//!   table plane, which the sensor cannot get from the background; needed when another
//!   object hides the contact edge), then with every link kept. Pixels solved this way are
//!   not used as rim points.
//! - **The table plane** is fitted to the whole frame's reliable depth (it is the
//!   dominant plane; the crop of an object at the back may show more wall than table).
//!
//! Entry points: [`reconstruct_scene`] for a frame ([`SceneEvidence`]; [`reconstruct_prepared`]
//! when its [`PreparedEvidence`] is at hand), or
//! [`ObjectEvidence::from_scene`] and [`reconstruct_object`] for one instance.
//!
//! Bad input: mismatched sizes and invalid intrinsics are errors; an instance id that has
//! no pixel is [`DepthError::Object`]; a crop without any reliable depth is retried with the
//! whole frame as the crop, then reported; [`reconstruct_scene`] falls back per object to
//! the one-step whole-frame solve and, if even that has no observation (all depth
//! missing), fails with the solver's [`DepthError::NoObservations`]. Outputs never
//! contain NaN (unsolvable pixels stay 0, "no depth").

pub mod panel;
pub mod plausibility;
pub mod regions;

use crate::DepthError;
use crate::baselines::{FrameInput, cleargrasp_style};
use crate::evidence::{PreparedEvidence, SceneEvidence, fit_table_plane};
use crate::solver::{CompletionInput, CompletionParams, PoorlyAnchoredPolicy, complete_depth};
use a4t_core::labels::{Affordance, Boundary};
use a4t_core::pose::dot;
use a4t_core::{DepthMap, Image, ImageSize, Intrinsics, LabelMap, NormalMap};
use a4t_geom::{Plane, RansacConfig, fit_plane_ransac, fit_plane_with_normal_ransac};
use plausibility::{PlausibilityParams, assess};
use regions::{PlannedStep, RegionGraph, RegionParams, StepKind, plan_steps};

/// A rectangle of the full frame (the object's crop).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct CropWindow {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// Size of the crop.
    pub size: ImageSize,
}

impl CropWindow {
    /// The bounding box of the pixels of `labels` equal to `id`, grown by `margin_px` on
    /// every side and clipped to the image; `None` when no pixel has that id.
    pub fn around_label(labels: &LabelMap, id: u8, margin_px: usize) -> Option<Self> {
        let (w, h) = (labels.width(), labels.height());
        let (mut y0, mut x0, mut y1, mut x1) = (usize::MAX, usize::MAX, 0, 0);
        for y in 0..h {
            for x in 0..w {
                if labels.get(y, x) == id {
                    y0 = y0.min(y);
                    x0 = x0.min(x);
                    y1 = y1.max(y);
                    x1 = x1.max(x);
                }
            }
        }
        if y0 == usize::MAX {
            return None;
        }
        let (ya, xa) = (y0.saturating_sub(margin_px), x0.saturating_sub(margin_px));
        let (yb, xb) = ((y1 + margin_px).min(h - 1), (x1 + margin_px).min(w - 1));
        Some(Self {
            x0: xa,
            y0: ya,
            size: ImageSize::new(xb - xa + 1, yb - ya + 1),
        })
    }

    /// The whole image.
    pub fn full(size: ImageSize) -> Self {
        Self { x0: 0, y0: 0, size }
    }

    /// The camera of the crop: the same focal lengths, the principal point shifted.
    pub fn intrinsics(&self, k: &Intrinsics) -> Intrinsics {
        Intrinsics {
            width: self.size.width,
            height: self.size.height,
            cx: k.cx - self.x0 as f64,
            cy: k.cy - self.y0 as f64,
            ..*k
        }
    }

    /// Cuts this window out of `img`.
    pub fn crop<T: Clone, const C: usize>(&self, img: &Image<T, C>) -> Image<T, C> {
        img.crop(self.y0, self.x0, self.size)
    }
}

/// One instance, cropped: everything a reconstruction of it needs.
#[derive(Debug, Clone)]
pub struct ObjectEvidence {
    /// The instance id in the frame.
    pub instance_id: u8,
    /// Where the crop lies in the frame.
    pub window: CropWindow,
    /// The crop's camera.
    pub intrinsics: Intrinsics,
    /// 1 = this object's pixels.
    pub mask: LabelMap,
    /// Reliable depth: the raw depth with every transparent pixel (of any instance) removed.
    pub observed_depth: DepthMap,
    /// The raw sensor depth as measured (invalid → 0), transparent pixels included: only a
    /// last-resort anchor for a region nothing else anchors.
    pub raw_depth: DepthMap,
    /// 1 = a pixel of any instance (its depth is unknown, it is never a filled hole).
    pub transparent: LabelMap,
    /// The table plane (camera frame), if known: fitted to the whole frame's reliable
    /// depth by [`ObjectEvidence::from_scene`] (the table is the frame's dominant plane; a
    /// crop of an object at the back may hold more wall than table).
    pub table: Option<Plane>,
    /// Affordance ids.
    pub affordance: LabelMap,
    /// Boundary ids.
    pub boundary: LabelMap,
    /// Normals (a4t convention).
    pub normals: NormalMap,
    /// B_p.
    pub boundary_weight: Image<f32, 1>,
}

impl ObjectEvidence {
    /// Crops instance `instance_id` of `scene` with `margin_px` around its box (prepares the
    /// frame's evidence for this one object; [`ObjectEvidence::from_prepared`] reuses it).
    pub fn from_scene(
        scene: &SceneEvidence<'_>,
        instance_id: u8,
        margin_px: usize,
    ) -> Result<Self, DepthError> {
        let prepared = scene.prepare()?;
        Self::from_prepared(scene, &prepared, instance_id, margin_px)
    }

    /// Crops instance `instance_id` of `scene`, whose evidence `prepared` derived once.
    pub fn from_prepared(
        scene: &SceneEvidence<'_>,
        prepared: &PreparedEvidence,
        instance_id: u8,
        margin_px: usize,
    ) -> Result<Self, DepthError> {
        let window =
            CropWindow::around_label(scene.instances, instance_id, margin_px).ok_or_else(|| {
                DepthError::Object {
                    instance_id,
                    reason: "the instance mask is empty".into(),
                }
            })?;
        Ok(Self::with_window(scene, prepared, instance_id, window))
    }

    fn with_window(
        scene: &SceneEvidence<'_>,
        prepared: &PreparedEvidence,
        instance_id: u8,
        window: CropWindow,
    ) -> Self {
        let instances = window.crop(scene.instances);
        Self {
            instance_id,
            window,
            intrinsics: window.intrinsics(scene.intrinsics),
            mask: instances.map(|k| [u8::from(k[0] == instance_id)]),
            observed_depth: window.crop(&prepared.opaque_depth),
            // Cropped first: sanitising is per pixel, and the frame is bigger than the crop.
            raw_depth: window.crop(scene.raw_depth).sanitized(),
            transparent: instances.map(|k| [u8::from(k[0] != 0)]),
            table: prepared.table,
            affordance: window.crop(scene.affordance),
            boundary: window.crop(scene.boundary),
            normals: window.crop(scene.normals),
            boundary_weight: window.crop(&prepared.boundary_weight),
        }
    }
}

/// How the rim plane of a [`StepKind::RimPlane`] step is fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RimPlaneMode {
    /// Normal fixed to the table's (fitted to the surrounding opaque points), offset by
    /// 1-point RANSAC; falls back to [`RimPlaneMode::Free`] without a table fit.
    TableParallel,
    /// 3-point RANSAC with SVD refit on the rim points.
    Free,
}

/// Knobs of the multi-step reconstruction.
#[derive(Debug, Clone, PartialEq)]
pub struct MultistepParams {
    /// The global optimisation's weights (ClearGrasp's by default).
    pub completion: CompletionParams,
    /// Region analysis.
    pub regions: RegionParams,
    /// Rim and table RANSAC.
    pub ransac: RansacConfig,
    /// Rim plane variant.
    pub rim_plane: RimPlaneMode,
    /// Give a rim step's target its plane depths (off: an ablation that solves it from
    /// whatever else anchors it).
    pub use_rim_plane: bool,
    /// Crop margin around the instance box, as a fraction of the box's larger side …
    pub margin_frac: f64,
    /// … but at least this many pixels.
    pub margin_min_px: usize,
    /// Cut links across occlusion boundaries to pinned pixels (see the module doc).
    pub cut_occlusion_links: bool,
    /// Last-resort raw readings on glass are used only this far in front of the table
    /// plane (metres); nearer to it they saw the table through the glass.
    pub raw_margin_m: f64,
    /// … and only within this depth of the nearest tenth of those readings (metres; a
    /// container's depth extent).
    pub raw_extent_m: f64,
    /// Solve the crop's opaque pixels without depth (sensor holes) together with each
    /// step, as a whole-image solve does, so that a contact edge next to a hole is still
    /// anchored by the table beyond it.
    pub fill_surround_holes: bool,
    /// Put rim points on the pixel edge between the rim's two sides (each side's tangent
    /// plane met by the ray through the edge midpoint) instead of at pixel centres: a
    /// pixel next to the rim sees the surface up to one pixel beyond it, which at
    /// 640x360 and 0.5 m is a few millimetres of depth on a steep wall.
    pub subpixel_rim: bool,
    /// Tangent-plane extrapolation is used only where the view ray and the normal make an
    /// angle with |cos| at least this (not grazing).
    pub min_view_cos: f64,
    /// A boundary pair of a rim step is on the near rim when stepping out of the target
    /// brings the rim plane nearer by more than this (metres per pixel); a pair with less
    /// slope either way (the rim's sides) is judged by the labels.
    pub near_rim_slope_m: f64,
    /// A free-fit rim plane more than this far from parallel to the table is rejected
    /// (radians).
    pub max_rim_tilt_rad: f64,
    /// A plane depth is used only within this factor of the rim points' median depth.
    pub max_plane_depth_ratio: f64,
    /// After every object is pasted, solve every pixel of the frame still without depth
    /// (sensor holes, object pixels a step left unsolved, glass the masks missed) with
    /// everything else pinned, as the one-step methods fill them: a completed depth map has
    /// no holes where the surroundings determine it.
    pub fill_frame_holes: bool,
    /// Contact edges from geometry when the labels give the object none: an object pixel
    /// in the lowest [`GEOMETRIC_CONTACT_BAND`] of the object's box whose neighbour below
    /// is an opaque pixel on the table plane within this distance (metres) is where the
    /// object stands on the table (`None`: labels only). A predicted boundary map finds
    /// few contact edges (IoU ≈ 0.2) and calls most of the silhouette occlusion, which
    /// leaves the object unanchored. Off by default: on the 20 test scenes of
    /// `a4t eval depth --data /tmp/ds200` (README) 0.01 m takes the predicted-input RMSE
    /// from 0.069 to 0.058–0.062 m but the oracle one from 0.012 to 0.10–0.13 m: objects
    /// whose base is hidden by another object get a contact edge on whatever table shows
    /// below them and the contact solve drifts. With predicted inputs and
    /// [`RawReadings::EveryStep`] it no longer helps (0.0432 → 0.0434 m with it; real
    /// frames 0.051 → 0.054), so nothing turns it on.
    pub geometric_contact_tol_m: Option<f64>,
    /// Check each object's result for physical plausibility ([`plausibility`]) and take the
    /// object's one-step solve instead where it is clearly more plausible (`None`: never).
    /// Off by default: on the 20 test scenes of `a4t eval depth --data /tmp/ds200` (README)
    /// it takes the predicted-input RMSE from 0.071 to 0.069 m but the oracle one from
    /// 0.0102 to 0.0122 m — the simulated sensor does read nearer than the true surface
    /// next to other objects (its stereo window mixes them in), so "behind the raw
    /// reading" also flags correct results. With predicted inputs and
    /// [`RawReadings::EveryStep`] it changes nothing measurable (0.0432 m either way), so
    /// nothing turns it on.
    pub plausibility: Option<PlausibilityParams>,
    /// When the object's own raw readings enter the solves (`None`: the caller did not
    /// choose; this crate then uses [`RawReadings::LastResort`], the paper's choice, and
    /// `a4t_pipeline` picks by the evidence: [`RawReadings::EveryStep`] when any input is
    /// predicted).
    pub raw_readings: Option<RawReadings>,
    /// Which of the object's raw readings are dropped as seen through the glass, whenever
    /// they enter a solve (every step or last resort).
    pub raw_local: RawLocalFilter,
    /// The last-resort attempt's readings behind a weak fit of the step dropped before its
    /// solve ([`RawTrim`]; `None`: solved with the readings as filtered).
    pub raw_trim: Option<RawTrim>,
}

/// When the raw sensor readings on an object's own pixels are observations.
///
/// The paper removes them (DESIGN.md, multi-step step 1): glass reads wrong. But where
/// the simulated and the real D435 read glass at all, most readings are right or behind
/// the surface (the background through the glass), and the filter of
/// [`RawReadings::LastResort`] drops those at or behind the table plane and beyond a
/// container's extent; predicted normals, meanwhile, err by 30–50° on glass, so a shape
/// solved from them alone drifts. Measured with `a4t eval depth --inputs predicted`
/// (README): `EveryStep` takes the all-predicted RMSE from 0.062 to 0.043 m (contain 0.059
/// → 0.041) on the 20 test scenes of seed 1, 0.066 → 0.036 on seed 2, and 0.061 → 0.051
/// on the real frames; with [`RawLocalFilter`] 0.034 (contain 0.035) and 0.027. With
/// every input exact it costs (0.010 → 0.033: the true normals are better than the
/// readings), so it is not the default.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RawReadings {
    /// Only when nothing else anchors a step's target (the second attempt, after links
    /// across occlusion boundaries are cut).
    LastResort,
    /// As observations in every step's first attempt, with the same filter and
    /// [`RawLocalFilter`] (DeepCompletion keeps all raw depth; this keeps the plausible
    /// part of it inside the multi-step structure).
    EveryStep,
}

impl Default for MultistepParams {
    /// ClearGrasp's weights; margins and RANSAC tuned for 256x144–640x360 frames of
    /// containers at 0.3–1.5 m.
    fn default() -> Self {
        Self {
            completion: CompletionParams {
                poorly_anchored: PoorlyAnchoredPolicy::Report,
                ..CompletionParams::CLEARGRASP
            },
            regions: RegionParams::default(),
            ransac: RansacConfig::default(),
            rim_plane: RimPlaneMode::TableParallel,
            use_rim_plane: true,
            margin_frac: 0.25,
            margin_min_px: 8,
            cut_occlusion_links: true,
            fill_surround_holes: true,
            raw_margin_m: 0.01,
            raw_extent_m: 0.15,
            subpixel_rim: true,
            min_view_cos: 0.2,
            max_plane_depth_ratio: 1.5,
            max_rim_tilt_rad: 30f64.to_radians(),
            near_rim_slope_m: 1e-4,
            fill_frame_holes: true,
            geometric_contact_tol_m: None,
            plausibility: None,
            raw_readings: None,
            raw_local: RawLocalFilter::default(),
            raw_trim: Some(RawTrim::default()),
        }
    }
}

/// One executed step, kept for debugging and for the panel.
#[derive(Debug, Clone)]
pub struct TraceStep {
    /// What the step did.
    pub kind: StepKind,
    /// Classes solved.
    pub targets: Vec<Affordance>,
    /// Classes propagated from.
    pub sources: Vec<Affordance>,
    /// The unknowns of the step's first solve: its target pixels plus the filled sensor
    /// holes around the object.
    pub solve_mask: LabelMap,
    /// The observation that solve saw (pinned pixels and the target's own observations,
    /// e.g. the rim plane's depths).
    pub observation: DepthMap,
    /// The crop's depth after the step (surround plus every object pixel solved so far).
    pub depth: DepthMap,
    /// The rim plane, for a rim step.
    pub plane: Option<Plane>,
    /// Rim points the plane was fitted to.
    pub rim_points: usize,
    /// Target boundary pixels that got a plane depth.
    pub plane_observations: usize,
    /// Anything unusual (a fallback taken), for the log.
    pub note: Option<String>,
}

/// Every step of one object's reconstruction.
#[derive(Debug, Clone)]
pub struct ReconstructionTrace {
    /// The instance.
    pub instance_id: u8,
    /// Where the crop lies in the frame.
    pub window: CropWindow,
    /// 1 = the object's pixels in the crop.
    pub mask: LabelMap,
    /// The steps in order.
    pub steps: Vec<TraceStep>,
    /// The crop's final depth.
    pub depth: DepthMap,
    /// Object pixels left without depth (0) at the end.
    pub unsolved_px: usize,
}

impl ReconstructionTrace {
    /// Writes the object's reconstructed pixels into the full-frame `dst`.
    pub fn paste_into(&self, dst: &mut DepthMap) {
        let w = self.window;
        for y in 0..w.size.height {
            for x in 0..w.size.width {
                if self.mask.get(y, x) != 0 {
                    let (fy, fx) = (w.y0 + y, w.x0 + x);
                    if fy < dst.height() && fx < dst.width() {
                        dst.set(fy, fx, self.depth.get(y, x));
                    }
                }
            }
        }
    }

    /// The step kinds in order (for logs and tests).
    pub fn kinds(&self) -> Vec<StepKind> {
        self.steps.iter().map(|s| s.kind).collect()
    }
}

/// 4-neighbours of linear index `p` in a `w`×`h` image.
fn neighbours(p: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (y, x) = (p / w, p % w);
    [
        (y > 0).then(|| p - w),
        (y + 1 < h).then(|| p + w),
        (x > 0).then(|| p - 1),
        (x + 1 < w).then(|| p + 1),
    ]
    .into_iter()
    .flatten()
}

/// Reconstructs one object (see the module doc); the result's `depth` is the crop with
/// the object's pixels filled.
pub fn reconstruct_object(
    ev: &ObjectEvidence,
    params: &MultistepParams,
) -> Result<ReconstructionTrace, DepthError> {
    let size = ev.mask.size();
    let (w, h) = (size.width, size.height);
    let n = size.area();
    let bad = |reason: String| DepthError::Object {
        instance_id: ev.instance_id,
        reason,
    };
    for (what, s) in [
        ("observed_depth", ev.observed_depth.size()),
        ("raw_depth", ev.raw_depth.size()),
        ("transparent", ev.transparent.size()),
        ("affordance", ev.affordance.size()),
        ("boundary", ev.boundary.size()),
        ("normals", ev.normals.size()),
        ("boundary_weight", ev.boundary_weight.size()),
        ("intrinsics", ev.intrinsics.size()),
    ] {
        a4t_core::SizeMismatch::check(what, size, s)?;
    }
    let object: Vec<bool> = ev.mask.as_slice().iter().map(|&m| m != 0).collect();
    if !object.iter().any(|&o| o) {
        return Err(bad("the instance mask is empty".into()));
    }
    let boundary = match (params.geometric_contact_tol_m, ev.table) {
        (Some(tol), Some(table)) => with_geometric_contacts(ev, &table, tol),
        _ => ev.boundary.clone(),
    };
    let graph = RegionGraph::build(&ev.mask, &ev.affordance, &boundary, &params.regions)
        .ok_or_else(|| bad("label maps of different sizes".into()))?;
    let mut plan = plan_steps(&graph, &params.regions);
    // Object pixels outside every region (unlabelled) are solved with the last step.
    let in_region: Vec<bool> = {
        let mut v = vec![false; n];
        for r in &graph.regions {
            for &p in &r.pixels {
                v[p] = true;
            }
        }
        v
    };
    let unlabelled: Vec<usize> = (0..n).filter(|&p| object[p] && !in_region[p]).collect();
    if plan.is_empty()
        || (!unlabelled.is_empty()
            && plan
                .last()
                .is_some_and(|s| s.kind != StepKind::Fill && s.kind != StepKind::OneStep))
    {
        plan.push(PlannedStep {
            kind: if plan.is_empty() {
                StepKind::OneStep
            } else {
                StepKind::Fill
            },
            targets: Vec::new(),
            sources: Vec::new(),
        });
    }
    let occl: Vec<bool> = boundary
        .as_slice()
        .iter()
        .map(|&b| b == Boundary::Occlusion as u8)
        .collect();
    let observed = ev.observed_depth.sanitized();
    if !observed.as_slice().iter().any(|&d| d > 0.0) {
        return Err(DepthError::NoObservations {
            width: w,
            height: h,
            unknowns: object.iter().filter(|&&o| o).count(),
        });
    }
    let mut depth: Vec<f32> = observed.as_slice().to_vec();
    let mut solved = vec![false; n];
    // Pixels solved only by a fallback attempt (weakly anchored): not used as rim points.
    let mut weak = vec![false; n];
    // The frame's table plane, else one fitted in the crop.
    let table = ev.table.or_else(|| {
        fit_table_plane(
            &ev.observed_depth,
            &ev.transparent,
            &ev.intrinsics,
            &params.ransac,
            0.5,
        )
    });
    let table_n = match params.rim_plane {
        RimPlaneMode::TableParallel => table.map(|t| t.normal),
        RimPlaneMode::Free => None,
    };
    let aff_of = |rs: &[usize]| -> Vec<Affordance> {
        rs.iter().map(|&r| graph.regions[r].affordance).collect()
    };

    let mut steps = Vec::new();
    let last = plan.len() - 1;
    for (si, step) in plan.iter().enumerate() {
        // The step's target pixels.
        let mut target = vec![false; n];
        match step.kind {
            StepKind::OneStep => {
                target.copy_from_slice(&object);
            }
            _ => {
                for &r in &step.targets {
                    for &p in &graph.regions[r].pixels {
                        target[p] = true;
                    }
                }
            }
        }
        if si == last {
            // Whatever is still unsolved (unlabelled pixels, failed steps) goes last.
            for p in 0..n {
                if object[p] && !solved[p] {
                    target[p] = true;
                }
            }
        }
        let mut note = None;
        let mut obs: Vec<f32> = depth.clone();
        for p in 0..n {
            if target[p] || (object[p] && !solved[p]) {
                obs[p] = 0.0;
            }
        }
        // The rim plane: observations on the target's boundary away from the rim.
        let (mut plane, mut rim_points, mut plane_obs) = (None, 0, 0);
        if step.kind == StepKind::RimPlane && params.use_rim_plane {
            let mut source = vec![false; n];
            for &r in &step.sources {
                for &p in &graph.regions[r].pixels {
                    source[p] = true;
                }
            }
            match rim_plane(ev, params, table_n, &target, &source, &depth, &weak) {
                Ok((pl, count, median)) => {
                    rim_points = count;
                    let k = &ev.intrinsics;
                    let ratio = params.max_plane_depth_ratio;
                    let plane_z = |u: f64, v: f64| pl.intersect_pixel(k, u, v).map(|(z, _)| z);
                    for p in 0..n {
                        if !target[p] {
                            continue;
                        }
                        // The target's boundary pairs that are not across the
                        // discontinuous edge from the solved source ("the rest of the
                        // neighbour's boundary", DESIGN.md step 3).
                        let (y, x) = ((p / w) as f64, (p % w) as f64);
                        let (mut sum, mut cnt) = (0.0, 0usize);
                        for q in neighbours(p, w, h) {
                            if target[q] {
                                continue;
                            }
                            let (qy, qx) = ((q / w) as f64, (q % w) as f64);
                            // Which side of the rim is this? Stepping out of the target
                            // towards where the rim plane comes nearer the camera crosses
                            // the near rim: the target's pixels there see deeper surfaces
                            // (the inside), not the rim. Elsewhere (the far rim, the sides)
                            // the target's surface meets the rim. When the plane is seen
                            // face-on (no depth slope), fall back to the labels: a pair
                            // with the solved source across an occlusion boundary.
                            let slope = plane_z(qx, qy).zip(plane_z(x, y)).map(|(zq, zp)| zq - zp);
                            let near_side = match slope {
                                Some(dz) if dz.abs() > 1e-5 => dz < -params.near_rim_slope_m,
                                _ => source[q] && (occl[p] || occl[q]),
                            };
                            if near_side
                                || (slope.is_some_and(|dz| dz.abs() <= params.near_rim_slope_m)
                                    && source[q]
                                    && (occl[p] || occl[q]))
                            {
                                continue;
                            }
                            let z = if params.subpixel_rim {
                                // The rim lies between p and q: meet the plane on the ray
                                // through their midpoint, then follow p's tangent plane
                                // back to p's ray.
                                pl.intersect_pixel(k, (x + qx) / 2.0, (y + qy) / 2.0)
                                    .and_then(|(_, xe)| {
                                        depth_on_tangent(
                                            k,
                                            x,
                                            y,
                                            xe,
                                            ev.normals.at(p / w, p % w),
                                            params.min_view_cos,
                                        )
                                    })
                            } else {
                                pl.intersect_pixel(k, x, y).map(|(z, _)| z)
                            };
                            if let Some(z) = z.filter(|z| {
                                z.is_finite() && *z > median / ratio && *z < median * ratio
                            }) {
                                sum += z;
                                cnt += 1;
                            }
                        }
                        if cnt > 0 {
                            obs[p] = (sum / cnt as f64) as f32;
                            plane_obs += 1;
                        }
                    }
                    plane = Some(pl);
                    if plane_obs == 0 {
                        note = Some("rim plane gave no boundary observation".to_string());
                    }
                }
                Err(why) => note = Some(format!("no rim plane ({why}); solved as fill")),
            }
        }
        // Pixels left out of this step: pinned or hole pixels across an occlusion
        // boundary from a target pixel (module doc).
        let cut = if params.cut_occlusion_links {
            occlusion_cut(&target, &occl, w, h)
        } else {
            vec![false; n]
        };
        // Attempts, best first: links across occlusion boundaries cut; then the same with
        // the target's own raw sensor depth as a weak anchor (an object whose contact
        // edge is hidden has nothing else); then every link kept, as a whole-image solve.
        // With `RawReadings::EveryStep` the readings come first, before the plain cut.
        let mut attempts = Vec::new();
        if params.raw_readings == Some(RawReadings::EveryStep) {
            attempts.push(Attempt::RawDepthFirst);
        }
        if params.cut_occlusion_links {
            attempts.push(Attempt::Cut);
            attempts.push(Attempt::CutWithRawDepth);
        }
        attempts.push(Attempt::AllLinks);
        // Each attempt solves the target pixels still unsolved, with those solved by an
        // earlier attempt pinned.
        let mut remaining = target.clone();
        let mut first_view: Option<(DepthMap, LabelMap)> = None;
        let mut last_err = None;
        let mut used = Vec::new();
        for (ai, &attempt) in attempts.iter().enumerate() {
            if !remaining.iter().any(|&r| r) {
                break;
            }
            let final_try = ai + 1 == attempts.len();
            let mut o = obs.clone();
            for p in 0..n {
                if target[p] && !remaining[p] {
                    o[p] = depth[p];
                }
            }
            let use_cut = attempt != Attempt::AllLinks;
            if use_cut {
                for q in 0..n {
                    if cut[q] {
                        o[q] = 0.0;
                    }
                }
            }
            // The last-resort attempt's raw readings (trimmed before its solve, below).
            let mut added_readings: Option<Vec<bool>> = None;
            if matches!(attempt, Attempt::CutWithRawDepth | Attempt::RawDepthFirst) {
                // The observations before the readings, to tell which ones were added.
                // Readings behind their neighbours are dropped in the last-resort attempt
                // too: there they anchor objects with no contact edge (a base hidden behind
                // a cup in front), and a reading through the glass pulled the thin far-rim
                // band centimetres down (`a4t eval manipulation --data /tmp/ds200`, oracle
                // inputs: a4t all / contain RMSE 0.0102 / 0.0057 → 0.0085 / 0.0041, picking
                // 85 → 96 %; seed 2: 0.0191 / 0.0176 → 0.0183 / 0.0166).
                let before = o.clone();
                let any =
                    add_plausible_raw_readings(ev, params, table.as_ref(), &remaining, &mut o);
                let fx = ev.intrinsics.fx;
                drop_readings_behind_their_neighbours(
                    &before,
                    &mut o,
                    (w, h, fx),
                    &params.raw_local,
                );
                if !any {
                    // Nothing to add: a first attempt without readings is the cut one.
                    continue;
                }
                if attempt == Attempt::CutWithRawDepth {
                    added_readings = Some((0..n).map(|p| before[p] <= 0.0 && o[p] > 0.0).collect());
                }
            }
            // Unknowns: the remaining target, plus the crop's opaque pixels without depth
            // (sensor holes, often right at contact edges), solved with it as a
            // whole-image solve would, unless cut.
            let transparent = ev.transparent.as_slice();
            let candidate: Vec<bool> = (0..n)
                .map(|p| {
                    params.fill_surround_holes
                        && !remaining[p]
                        && transparent[p] == 0
                        && o[p] <= 0.0
                        && !(use_cut && cut[p])
                })
                .collect();
            let unknown: Vec<bool> = (0..n).map(|p| remaining[p] || candidate[p]).collect();
            let policy = if final_try {
                PoorlyAnchoredPolicy::Report
            } else {
                PoorlyAnchoredPolicy::SetZero
            };
            let keep = anchored_unknowns(&unknown, &o, w, h);
            let mask: Vec<u8> = (0..n).map(|p| u8::from(keep[p])).collect();
            let mask = LabelMap::try_new(size, mask).map_err(|e| bad(e.to_string()))?;
            let mut o = DepthMap::try_new(size, o).map_err(|e| bad(e.to_string()))?;
            if let (Some(added), Some(trim)) = (&added_readings, &params.raw_trim) {
                o = trim_readings_behind_the_fit(ev, params, o, &mask, added, trim);
            }
            match solve(ev, params, &o, &mask, policy) {
                Ok(sol) => {
                    let mut got = 0;
                    for p in 0..n {
                        let v = sol.as_slice()[p];
                        if remaining[p] && v.is_finite() && v > 0.0 {
                            depth[p] = v;
                            solved[p] = true;
                            weak[p] = attempt.is_fallback();
                            remaining[p] = false;
                            got += 1;
                        }
                    }
                    if got > 0 && attempt.is_fallback() {
                        used.push(attempt.note());
                    }
                }
                Err(e) => last_err = Some(e.to_string()),
            }
            if first_view.is_none() {
                first_view = Some((o, mask));
            }
        }
        if !used.is_empty() {
            note = Some(used.join("; "));
        } else if remaining.iter().any(|&r| r)
            && let Some(e) = last_err
        {
            note = Some(format!("solve failed: {e}"));
        }
        let (obs_map, solve_mask) = match first_view {
            Some(v) => v,
            None => (
                DepthMap::try_new(size, obs).map_err(|e| bad(e.to_string()))?,
                LabelMap::try_new(size, target.iter().map(|&t| u8::from(t)).collect())
                    .map_err(|e| bad(e.to_string()))?,
            ),
        };
        steps.push(TraceStep {
            kind: step.kind,
            targets: aff_of(&step.targets),
            sources: aff_of(&step.sources),
            solve_mask,
            observation: obs_map,
            depth: DepthMap::try_new(size, depth.clone()).map_err(|e| bad(e.to_string()))?,
            plane,
            rim_points,
            plane_observations: plane_obs,
            note,
        });
    }
    let unsolved_px = (0..n).filter(|&p| object[p] && !solved[p]).count();
    for p in 0..n {
        if object[p] && !solved[p] {
            depth[p] = 0.0;
        }
    }
    if unsolved_px == object.iter().filter(|&&o| o).count() {
        let why = steps
            .iter()
            .rev()
            .find_map(|s| s.note.clone())
            .unwrap_or_else(|| "no step solved any pixel".into());
        return Err(bad(why));
    }
    Ok(ReconstructionTrace {
        instance_id: ev.instance_id,
        window: ev.window,
        mask: ev.mask.clone(),
        steps,
        depth: DepthMap::try_new(size, depth).map_err(|e| bad(e.to_string()))?,
        unsolved_px,
    })
}

/// The fraction of an object's box height, from its bottom, where geometric contact edges
/// may lie: the front arc of the base ellipse, seen from 20–60° above the table.
pub const GEOMETRIC_CONTACT_BAND: f64 = 0.15;

/// The crop's boundary labels with the geometric contact edges added (see
/// [`MultistepParams::geometric_contact_tol_m`]): both pixels of each object-above-table
/// pair are labelled contact (labels sit on both sides of a mask edge, as the generator's
/// and ClearGrasp's are widened by a pixel).
fn with_geometric_contacts(ev: &ObjectEvidence, table: &Plane, tol_m: f64) -> LabelMap {
    let mut out = ev.boundary.clone();
    let (w, h) = (ev.mask.width(), ev.mask.height());
    let contact = Boundary::Contact as u8;
    let labelled = (0..h)
        .flat_map(|y| (0..w).map(move |x| (y, x)))
        .any(|(y, x)| ev.mask.get(y, x) != 0 && ev.boundary.get(y, x) == contact);
    let object_row = |y: usize| (0..w).any(|x| ev.mask.get(y, x) != 0);
    let (Some(top), Some(bottom)) = (
        (0..h).find(|&y| object_row(y)),
        (0..h).rfind(|&y| object_row(y)),
    ) else {
        return out;
    };
    if labelled {
        return out;
    }
    // The side silhouette of a tapered cup also has the table below it, but behind the
    // wall: only the bottom band of the box can stand on the table.
    let band_top = bottom - ((bottom - top) as f64 * GEOMETRIC_CONTACT_BAND).round() as usize;
    let mut pairs = Vec::new();
    for y in band_top..h.saturating_sub(1) {
        for x in 0..w {
            let d = ev.observed_depth.get(y + 1, x);
            if ev.mask.get(y, x) == 0 || ev.transparent.get(y + 1, x) != 0 || d <= 0.0 {
                continue;
            }
            let q = ev.intrinsics.unproject(x as f64, (y + 1) as f64, d as f64);
            if table.signed_distance(q).abs() <= tol_m {
                pairs.push((y, x));
            }
        }
    }
    // A few table pixels below the object (its base mostly hidden by another object)
    // anchor nothing well: then the labels decide.
    if pairs.len() < GEOMETRIC_CONTACT_MIN_PX {
        return out;
    }
    for (y, x) in pairs {
        out.set(y, x, contact);
        out.set(y + 1, x, contact);
    }
    out
}

/// Fewest geometric contact pairs that make an object's contact edge.
pub const GEOMETRIC_CONTACT_MIN_PX: usize = 10;

/// How a step's solve is set up (see the attempts in [`reconstruct_object`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Attempt {
    /// Links cut, the target's own plausible raw readings as observations
    /// ([`RawReadings::EveryStep`]).
    RawDepthFirst,
    Cut,
    CutWithRawDepth,
    AllLinks,
}

impl Attempt {
    /// A last resort: its pixels are weakly anchored and not used as rim points.
    fn is_fallback(self) -> bool {
        matches!(self, Attempt::CutWithRawDepth | Attempt::AllLinks)
    }

    fn note(self) -> &'static str {
        match self {
            Attempt::Cut | Attempt::RawDepthFirst => "",
            Attempt::CutWithRawDepth => {
                "nothing anchors the region across continuous edges: its raw sensor depth was used as observation"
            }
            Attempt::AllLinks => {
                "nothing anchors the region: links across occlusion boundaries kept"
            }
        }
    }
}

/// Puts into `o` the remaining target's raw readings that may be the glass itself. Glass stands on the table, in front of it, so a reading at or
/// behind the table plane along the ray saw the background through the glass; and the
/// sensor almost never reads glass too near (DESIGN.md, "Details worth knowing"), but
/// through the glass it may see a far wall that is in front of the (infinite) table plane,
/// so only observations within the object's plausible depth extent of the nearest tenth
/// are kept (others on the remaining target are removed from `o`). Pixels that already
/// have an observation keep it. Returns whether any reading was in front of the table
/// (before the extent test).
fn add_plausible_raw_readings(
    ev: &ObjectEvidence,
    params: &MultistepParams,
    table: Option<&Plane>,
    remaining: &[bool],
    o: &mut [f32],
) -> bool {
    let (w, n) = (ev.mask.width(), remaining.len());
    let raw = ev.raw_depth.as_slice();
    let mut any = false;
    for p in 0..n {
        if !(remaining[p] && o[p] <= 0.0 && raw[p] > 0.0) {
            continue;
        }
        let (y, x) = ((p / w) as f64, (p % w) as f64);
        let in_front = table
            .and_then(|t| t.intersect_pixel(&ev.intrinsics, x, y))
            .is_some_and(|(zt, _)| (raw[p] as f64) < zt - params.raw_margin_m);
        if in_front {
            o[p] = raw[p];
            any = true;
        }
    }
    let mut zs: Vec<f32> = (0..n)
        .filter(|&p| remaining[p] && o[p] > 0.0)
        .map(|p| o[p])
        .collect();
    if !zs.is_empty() {
        zs.sort_by(f32::total_cmp);
        let far = zs[zs.len() / 10] + params.raw_extent_m as f32;
        for p in 0..n {
            if remaining[p] && o[p] > far {
                o[p] = 0.0;
            }
        }
    }
    any
}

/// Where [`RawReadings::EveryStep`] drops a raw reading that lies behind the readings
/// around it: the sensor almost never reads glass too near, so among the readings of a
/// neighbourhood the nearest ones are the glass and one well behind them saw through it
/// (the table or the background between the object's silhouette edges, which the table
/// test and the extent test of the last-resort filter keep when they are near enough).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawLocalFilter {
    /// Half side of the square window at the reading's depth, m (its pixels: this × fx /
    /// depth, at least 1).
    pub window_m: f64,
    /// The window's "near" depth is this quantile of its readings (0.1: the nearest tenth,
    /// not the nearest one, against noise).
    pub quantile: f64,
    /// A reading more than this behind its window's near depth is dropped, m.
    pub tolerance_m: f64,
}

impl Default for RawLocalFilter {
    /// Measured with `a4t eval depth --inputs predicted` (README): 0.043 → 0.034 m on the
    /// 20 test scenes of seed 1 (contain 0.041 → 0.035), 0.036 → 0.027 on seed 2; windows
    /// of 3–10 px (0.5–1.2 cm), quantiles 0.05–0.25 and tolerances of 1.5–5 cm all gave
    /// 0.034–0.037 on seed 1. A metric window, not a pixel one, so that a low-resolution
    /// frame's window does not span a whole region (a 15 px window on a 160x120 box scene
    /// dropped the true readings of the inside with the rest).
    fn default() -> Self {
        Self {
            window_m: 0.008,
            quantile: 0.1,
            tolerance_m: 0.03,
        }
    }
}

/// Applies [`RawLocalFilter`] to the readings that `o` has and `before` had not.
fn drop_readings_behind_their_neighbours(
    before: &[f32],
    o: &mut [f32],
    (w, h, fx): (usize, usize, f64),
    f: &RawLocalFilter,
) {
    let added = |o: &[f32], p: usize| before[p] <= 0.0 && o[p] > 0.0;
    let mut window = Vec::new();
    let mut dropped = Vec::new();
    for p in (0..w * h).filter(|&p| added(o, p)) {
        let r = ((f.window_m * fx / o[p] as f64).round() as usize).clamp(1, w.max(h));
        let (py, px) = (p / w, p % w);
        window.clear();
        for y in py.saturating_sub(r)..=(py + r).min(h - 1) {
            for x in px.saturating_sub(r)..=(px + r).min(w - 1) {
                if added(o, y * w + x) {
                    window.push(o[y * w + x]);
                }
            }
        }
        let k = ((window.len() - 1) as f64 * f.quantile) as usize;
        let (_, near, _) = window.select_nth_unstable_by(k, f32::total_cmp);
        if (o[p] - *near) as f64 > f.tolerance_m {
            dropped.push(p);
        }
    }
    for p in dropped {
        o[p] = 0.0;
    }
}

/// How the raw readings of an attempt are trimmed before its solve. The sensor almost
/// never reads glass too near, but a reading through the glass lies behind the surface by
/// the layer mix times the depth behind it (the container's far wall: a few centimetres),
/// and the local filter keeps such readings where no surface return is near. The step is
/// fitted with a weak data weight (the normals' shape, anchored by all readings together
/// rather than pinned at each), readings more than [`RawTrim::tolerance_m`] behind the fit
/// are dropped, and the fit repeated: a one-sided trimmed fit that ends on the front
/// envelope of the readings that agree with the normals. At most [`RawTrim::rounds`]
/// rounds, and never below [`RawTrim::min_kept`] of the readings.
///
/// Only in the last-resort attempt, where the normals are trusted to shape the object:
/// measured with `a4t eval depth|manipulation --data /tmp/ds200` (README), oracle inputs,
/// RMSE all / contain 0.0085 / 0.0041 → 0.0063 / 0.0038 m (seed 2: 0.0183 / 0.0166 →
/// 0.0178 / 0.0164), pouring 88 → 98 %, stacking 56 → 78 % (seed 2: 91 → 96 %, 64 → 82 %;
/// a tall cup whose base a bowl hides read its far wall 6 cm behind on half its readings
/// and came out 2.7 cm deep). With [`RawReadings::EveryStep`] and predicted normals, whose
/// shape is 30–50° wrong, the fit drops good readings: 0.0344 / 0.0347 → 0.0360 / 0.0437,
/// so that attempt is not trimmed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawTrim {
    /// w_D of the fit (the step's own solve keeps the completion's, 1000 by default).
    pub fit_data_weight: f64,
    /// A reading this far behind the fit is dropped, m.
    pub tolerance_m: f64,
    /// Fits at most.
    pub rounds: usize,
    /// Fraction of the attempt's readings that must survive, else the round is not applied.
    pub min_kept: f64,
}

impl Default for RawTrim {
    fn default() -> Self {
        Self {
            fit_data_weight: 10.0,
            tolerance_m: 0.01,
            rounds: 4,
            min_kept: 0.2,
        }
    }
}

/// The observation `o` with the `added` readings behind the weak fit removed, round by
/// round ([`RawTrim`]).
fn trim_readings_behind_the_fit(
    ev: &ObjectEvidence,
    params: &MultistepParams,
    mut o: DepthMap,
    mask: &LabelMap,
    added: &[bool],
    trim: &RawTrim,
) -> DepthMap {
    let fit_params = MultistepParams {
        completion: CompletionParams {
            data_weight: trim.fit_data_weight,
            ..params.completion
        },
        ..params.clone()
    };
    let unknown = mask.as_slice();
    for _ in 0..trim.rounds {
        let Ok(fit) = solve(ev, &fit_params, &o, mask, PoorlyAnchoredPolicy::Report) else {
            break;
        };
        let (obs, s) = (o.as_slice(), fit.as_slice());
        let readings: Vec<usize> = (0..obs.len())
            .filter(|&p| added[p] && unknown[p] != 0 && obs[p] > 0.0)
            .collect();
        let behind: Vec<usize> = readings
            .iter()
            .copied()
            .filter(|&p| s[p] > 0.0 && (obs[p] - s[p]) as f64 > trim.tolerance_m)
            .collect();
        let kept = readings.len() - behind.len();
        tracing::debug!(readings = readings.len(), behind = behind.len(), "raw trim");
        if behind.is_empty() || (kept as f64) < trim.min_kept * readings.len() as f64 {
            break;
        }
        for p in behind {
            o.as_mut_slice()[p] = 0.0;
        }
    }
    o
}

/// The unknowns connected (4-neighbours, through unknowns) to an observation: an observed
/// unknown or a pinned neighbour. A component cut off from every observation would make
/// the system singular (or drift to 0); its pixels wait for a later attempt.
fn anchored_unknowns(unknown: &[bool], obs: &[f32], w: usize, h: usize) -> Vec<bool> {
    let mut keep = vec![false; w * h];
    let mut stack: Vec<usize> = (0..w * h)
        .filter(|&p| {
            unknown[p] && (obs[p] > 0.0 || neighbours(p, w, h).any(|q| !unknown[q] && obs[q] > 0.0))
        })
        .collect();
    for &p in &stack {
        keep[p] = true;
    }
    while let Some(p) = stack.pop() {
        for q in neighbours(p, w, h) {
            if unknown[q] && !keep[q] {
                keep[q] = true;
                stack.push(q);
            }
        }
    }
    keep
}

/// The non-target pixels that touch a target pixel across an occlusion boundary (either
/// pixel labelled occlusion): they are left out of the step (module doc).
fn occlusion_cut(target: &[bool], occl: &[bool], w: usize, h: usize) -> Vec<bool> {
    let mut cut = vec![false; w * h];
    for p in 0..w * h {
        if !target[p] {
            continue;
        }
        for q in neighbours(p, w, h) {
            if !target[q] && (occl[p] || occl[q]) {
                cut[q] = true;
            }
        }
    }
    cut
}

/// One masked global optimisation on the crop.
fn solve(
    ev: &ObjectEvidence,
    params: &MultistepParams,
    obs: &DepthMap,
    mask: &LabelMap,
    policy: PoorlyAnchoredPolicy,
) -> Result<DepthMap, DepthError> {
    let input = CompletionInput {
        intrinsics: &ev.intrinsics,
        observed_depth: obs,
        normals: &ev.normals,
        boundary_weight: Some(&ev.boundary_weight),
        solve_mask: Some(mask),
    };
    let completion = CompletionParams {
        poorly_anchored: policy,
        ..params.completion
    };
    complete_depth(&input, &completion).map(|(d, _)| d)
}

/// The rim plane of a discontinuous step, fitted to one rim point per 4-neighbour pair
/// (solved source pixel, target pixel); returns the plane, the point count and the
/// points' median depth.
fn rim_plane(
    ev: &ObjectEvidence,
    params: &MultistepParams,
    table_n: Option<[f64; 3]>,
    target: &[bool],
    source: &[bool],
    depth: &[f32],
    weak: &[bool],
) -> Result<(Plane, usize, f64), String> {
    let (w, h) = (ev.mask.width(), ev.mask.height());
    let k = &ev.intrinsics;
    let mut pts = Vec::new();
    let mut zs = Vec::new();
    // Well-anchored source pixels only, unless fewer than 3 rim points are left then.
    let strong_pairs = (0..w * h)
        .filter(|&s| source[s] && depth[s] > 0.0 && !weak[s])
        .map(|s| neighbours(s, w, h).filter(|&t| target[t]).count())
        .sum::<usize>();
    let skip_weak = strong_pairs >= 3;
    for s in 0..w * h {
        if !source[s] || depth[s] <= 0.0 || (skip_weak && weak[s]) {
            continue;
        }
        let (y, x) = ((s / w) as f64, (s % w) as f64);
        let xs = k.unproject(x, y, depth[s] as f64);
        for t in neighbours(s, w, h).filter(|&t| target[t]) {
            // The rim point on the edge between s and t: s's tangent plane met by the ray
            // through the midpoint (the pixel centre itself when that is ill-conditioned).
            let (ty, tx) = ((t / w) as f64, (t % w) as f64);
            let n_s = ev.normals.at(s / w, s % w);
            let pt = params
                .subpixel_rim
                .then(|| {
                    let (u, v) = ((x + tx) / 2.0, (y + ty) / 2.0);
                    tangent_point(k, u, v, xs, n_s, params.min_view_cos)
                })
                .flatten()
                .unwrap_or(xs);
            pts.push(pt);
            zs.push(pt[2]);
        }
    }
    if pts.len() < 3 {
        return Err(format!("{} rim point(s) with known depth", pts.len()));
    }
    zs.sort_by(f64::total_cmp);
    let median = zs[zs.len() / 2];
    let fitted = match table_n {
        Some(nrm) => fit_plane_with_normal_ransac(&pts, nrm, &params.ransac)
            .ok()
            .filter(|res| res.num_inliers() * 2 >= pts.len())
            .and_then(|res| res.model),
        None => None,
    };
    let plane = match fitted {
        Some(p) => p,
        None => {
            let p = fit_plane_ransac(&pts, &params.ransac)
                .map_err(|e| e.to_string())?
                .model
                .ok_or("RANSAC found no rim plane")?;
            // A container's rim is parallel to the table it stands on: a free fit far
            // from that is a degenerate sample (e.g. only the near arc of the rim).
            if let Some(t) = table_n.and_then(|n| Plane::try_new(n, 0.0).ok())
                && p.angle_to(&t) > params.max_rim_tilt_rad
            {
                return Err(format!(
                    "free rim plane tilted {:.0}° from the table",
                    p.angle_to(&t).to_degrees()
                ));
            }
            p
        }
    };
    Ok((plane, pts.len(), median))
}

/// Whether the (unit-z) ray `r` sees a surface of normal `n` at an angle whose cosine is
/// at least `min_cos`, i.e. not grazing.
fn well_viewed(r: [f64; 3], n: [f64; 3], min_cos: f64) -> Option<f64> {
    let rn = dot(r, n);
    let (lr, ln) = (dot(r, r).sqrt(), dot(n, n).sqrt());
    (ln > 0.5 && rn.abs() >= min_cos * lr * ln).then_some(rn)
}

/// The point where the ray through `(u, v)` meets the plane through `x0` with normal `n`
/// (a pixel's tangent plane); `None` if the normal is invalid or the view grazing.
fn tangent_point(
    k: &Intrinsics,
    u: f64,
    v: f64,
    x0: [f64; 3],
    n: [f32; 3],
    min_cos: f64,
) -> Option<[f64; 3]> {
    let n = n.map(|c| c as f64);
    let r = k.ray(u, v);
    let rn = well_viewed(r, n, min_cos)?;
    let t = dot(x0, n) / rn;
    (t.is_finite() && t > 0.0).then(|| r.map(|c| c * t))
}

/// Depth of pixel `(x, y)` on the plane through `x0` with normal `n` (its tangent plane).
fn depth_on_tangent(
    k: &Intrinsics,
    x: f64,
    y: f64,
    x0: [f64; 3],
    n: [f32; 3],
    min_cos: f64,
) -> Option<f64> {
    tangent_point(k, x, y, x0, n, min_cos).map(|p| p[2])
}

/// A reconstructed frame.
#[derive(Debug, Clone)]
pub struct SceneReconstruction {
    /// The frame's depth: raw depth on opaque pixels (invalid → 0), reconstructed depth on
    /// every instance; never NaN.
    pub depth: DepthMap,
    /// One trace per object reconstructed by the multi-step method.
    pub traces: Vec<ReconstructionTrace>,
    /// Objects that fell back to the one-step whole-frame solve, with the reason.
    pub fallbacks: Vec<(u8, String)>,
}

/// Reconstructs every instance of a frame (module doc), in instance-id order.
pub fn reconstruct_scene(
    scene: &SceneEvidence<'_>,
    params: &MultistepParams,
) -> Result<SceneReconstruction, DepthError> {
    reconstruct_prepared(scene, &scene.prepare()?, params)
}

/// [`reconstruct_scene`] with the frame's evidence already prepared.
pub fn reconstruct_prepared(
    scene: &SceneEvidence<'_>,
    prepared: &PreparedEvidence,
    params: &MultistepParams,
) -> Result<SceneReconstruction, DepthError> {
    scene.validate()?;
    let mut out = prepared.opaque_depth.clone();
    let mut traces = Vec::new();
    let mut fallbacks = Vec::new();
    for id in scene.instance_ids() {
        let attempt = (|| -> Result<ReconstructionTrace, DepthError> {
            let window = CropWindow::around_label(scene.instances, id, 0).ok_or_else(|| {
                DepthError::Object {
                    instance_id: id,
                    reason: "the instance mask is empty".into(),
                }
            })?;
            let side = window.size.width.max(window.size.height) as f64;
            let margin = ((params.margin_frac * side).ceil() as usize).max(params.margin_min_px);
            let ev = ObjectEvidence::from_prepared(scene, prepared, id, margin)?;
            let (ev, trace) = match reconstruct_object(&ev, params) {
                Err(DepthError::NoObservations { .. }) => {
                    // Nothing reliable around the box: try the whole frame as the crop.
                    let full = CropWindow::full(scene.intrinsics.size());
                    let ev = ObjectEvidence::with_window(scene, prepared, id, full);
                    let t = reconstruct_object(&ev, params)?;
                    (ev, t)
                }
                other => (ev, other?),
            };
            Ok(match &params.plausibility {
                Some(p) => most_plausible(&ev, trace, params, p),
                None => trace,
            })
        })();
        match attempt {
            Ok(t) => {
                t.paste_into(&mut out);
                traces.push(t);
            }
            Err(e) => fallbacks.push((id, e.to_string())),
        }
    }
    if !fallbacks.is_empty() {
        let frame = FrameInput {
            boundary_weight: Some(&prepared.boundary_weight),
            ..FrameInput::from(scene)
        };
        let one = cleargrasp_style(&frame, &params.completion)?;
        let inst = scene.instances.as_slice();
        for (id, why) in &fallbacks {
            tracing::warn!(instance = id, reason = %why, "multi-step failed; one-step fallback");
            for (p, &k) in inst.iter().enumerate() {
                if k == *id {
                    out.as_mut_slice()[p] = one.as_slice()[p];
                }
            }
        }
    }
    let mut depth = out.sanitized();
    if params.fill_frame_holes {
        fill_holes(scene, prepared, params, &mut depth)?;
    }
    Ok(SceneReconstruction {
        depth,
        traces,
        fallbacks,
    })
}

/// `trace` when it is plausible ([`plausibility::assess`]); otherwise the object's one-step
/// solve (every link kept, one global optimisation of the whole object from its
/// surroundings) if that breaks the rules on clearly fewer pixels, with a note saying so.
fn most_plausible(
    ev: &ObjectEvidence,
    trace: ReconstructionTrace,
    params: &MultistepParams,
    p: &PlausibilityParams,
) -> ReconstructionTrace {
    let multi = assess(ev, &trace.depth, p);
    if multi.violations() <= p.max_violations {
        return trace;
    }
    let Ok(mut one) = reconstruct_object_one_step(ev, params) else {
        return trace;
    };
    let single = assess(ev, &one.depth, p);
    if single.violations() + p.max_violations >= multi.violations() {
        return trace;
    }
    if let Some(step) = one.steps.last_mut() {
        step.note = Some(format!(
            "multi-step result implausible on {:.0} % of the object's pixels (below the table \
             {:.0} %, too high {:.0} %, behind the raw reading {:.0} %, missing {:.0} %): \
             one-step solve taken ({:.0} %)",
            100.0 * multi.violations(),
            100.0 * multi.below_table,
            100.0 * multi.too_high,
            100.0 * multi.behind_raw,
            100.0 * multi.missing,
            100.0 * single.violations()
        ));
    }
    one
}

/// The object as one region with no boundary labels: one global optimisation of all its
/// pixels from the surrounding depth, no link cut (the one-step method, in the crop).
fn reconstruct_object_one_step(
    ev: &ObjectEvidence,
    params: &MultistepParams,
) -> Result<ReconstructionTrace, DepthError> {
    let flat = ObjectEvidence {
        affordance: ev.mask.map(|m| {
            [if m[0] != 0 {
                Affordance::WrapGrasp as u8
            } else {
                0
            }]
        }),
        boundary: ev.mask.map(|_| [0]),
        ..ev.clone()
    };
    let one = MultistepParams {
        cut_occlusion_links: false,
        geometric_contact_tol_m: None,
        plausibility: None,
        ..params.clone()
    };
    reconstruct_object(&flat, &one)
}

/// Solves the pixels of `depth` that are 0 with every other pixel pinned (masked mode);
/// holes no depth anchors stay 0.
fn fill_holes(
    scene: &SceneEvidence<'_>,
    prepared: &PreparedEvidence,
    params: &MultistepParams,
    depth: &mut DepthMap,
) -> Result<(), DepthError> {
    let holes = depth.map(|d| [u8::from(d[0] <= 0.0)]);
    if !holes.as_slice().iter().any(|&h| h != 0) || !depth.as_slice().iter().any(|&d| d > 0.0) {
        return Ok(());
    }
    let input = CompletionInput {
        intrinsics: scene.intrinsics,
        observed_depth: depth,
        normals: scene.normals,
        boundary_weight: Some(&prepared.boundary_weight),
        solve_mask: Some(&holes),
    };
    let completion = CompletionParams {
        poorly_anchored: PoorlyAnchoredPolicy::SetZero,
        ..params.completion
    };
    let (filled, _) = complete_depth(&input, &completion)?;
    *depth = filled.sanitized();
    Ok(())
}
