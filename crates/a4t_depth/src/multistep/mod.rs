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
//! intermediate depth is kept in a [`ReconstructionTrace`], and [`panel`] draws it. One
//! file per phase: `regions.rs` plans the steps, `rim.rs` gives a rim step its plane
//! observations, `attempts.rs` solves a step with its fallbacks (links cut, the object's
//! own readings filtered and trimmed, every link kept), `plausibility.rs` judges a result;
//! [`reconstruct_object`] composes them over a `StepState` (the depth, which pixels are
//! solved, which only weakly).
//!
//! Every solve is the depth2depth energy of [`crate::solver`] in masked mode: the step's
//! target pixels are unknowns, known pixels are pinned, pixels without depth take no part.
//! Where this departs from DESIGN.md's literal recipe, and why (each measured with
//! `a4t eval depth`, see the crate README / report):
//!
//! - **Occlusion links cut.** Links between a target pixel and a pixel across an
//!   occlusion boundary (either labelled occlusion) are cut by leaving that pixel out of
//!   the step: the depth jumps there, so the link can only pull the object onto the
//!   surface behind it (ClearGrasp damps the same links with B = (1 − P_occ)³). So are
//!   links to a pixel observed more than a container's depth extent behind the object's
//!   front (its nearest raw readings), labelled or not
//!   ([`MultistepParams::silhouette_extent_m`]), or beyond its footprint on the table
//!   ([`MultistepParams::footprint_margin_m`]), labelled or not: predicted boundaries
//!   miss most occlusion edges, and that pixel is the background past the object's
//!   silhouette.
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

mod attempts;
pub mod panel;
pub mod plausibility;
pub mod regions;
mod rim;

use crate::DepthError;
use crate::baselines::{FrameInput, cleargrasp_style};
use crate::evidence::{PreparedEvidence, SceneEvidence, fit_table_plane};
use crate::solver::{CompletionInput, CompletionParams, PoorlyAnchoredPolicy, complete_depth};
use a4t_core::labels::{Affordance, Boundary};
use a4t_core::{DepthMap, Image, ImageSize, Intrinsics, LabelMap, NormalMap};
use a4t_geom::{Plane, RansacConfig};
use plausibility::{PlausibilityParams, assess};
use regions::{PlannedStep, RegionGraph, RegionParams, StepKind, plan_steps};

pub use attempts::{RawLocalFilter, RawTrim};
use attempts::{
    cut_behind_the_object, object_footprint_far_depth, object_front_depth, occlusion_cut,
};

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
    /// An error about this object.
    fn error(&self, reason: String) -> DepthError {
        DepthError::Object {
            instance_id: self.instance_id,
            reason,
        }
    }

    /// Every map has the mask's size.
    fn check_sizes(&self) -> Result<(), a4t_core::SizeMismatch> {
        let size = self.mask.size();
        for (what, s) in [
            ("observed_depth", self.observed_depth.size()),
            ("raw_depth", self.raw_depth.size()),
            ("transparent", self.transparent.size()),
            ("affordance", self.affordance.size()),
            ("boundary", self.boundary.size()),
            ("normals", self.normals.size()),
            ("boundary_weight", self.boundary_weight.size()),
            ("intrinsics", self.intrinsics.size()),
        ] {
            a4t_core::SizeMismatch::check(what, size, s)?;
        }
        Ok(())
    }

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
    /// With `cut_occlusion_links`: links from the object to pixels observed more than this
    /// behind the object's front (its nearest raw readings) are cut as well, labelled or
    /// not (metres; a container's depth extent; `None`: only labelled boundaries cut).
    pub silhouette_extent_m: Option<f64>,
    /// With `cut_occlusion_links`: links from the object to pixels observed beyond its
    /// footprint on the table plane (the table depth under the bottom of its mask plus its
    /// width in metres) plus this margin are cut as well (metres; `None`: off). The table
    /// seen beside a bottle's upper half is 10–20 cm behind it, nearer than
    /// `silhouette_extent_m`, and a link to it pulls the glass onto the table. Predicted
    /// Table II a4t all RMSE (`a4t eval depth --inputs predicted`), off → 0.03 m: seeds 1,
    /// 2, 3 test / val 0.0283 / 0.0262, 0.0243 / 0.0282, 0.0238 / 0.0281 → 0.0280 /
    /// 0.0260, 0.0242 / 0.0279, 0.0236 / 0.0280; ClearGrasp's real frames 0.0429 → 0.0424.
    pub footprint_margin_m: Option<f64>,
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
    /// Whether a4t's own solves (the steps, the one-step fallback, the frame hole fill)
    /// damp the normal term by B_p, as ClearGrasp does (`None`: the caller did not choose;
    /// this crate then damps, and `a4t_pipeline` turns it off when the boundaries are
    /// predicted). a4t already cuts the links across occlusion labels; with a network's
    /// boundaries the damping, (1 − P_occlusion)³ on every pixel the network half sees as a
    /// boundary, frees those pixels from the normals, and the solve lets them drift (a tall
    /// cup's edge solved 5–85 cm behind it). With exact boundaries the damping is what
    /// holds the silhouettes (oracle RMSE 0.0057 m damped, 0.0156 m not). Measured with
    /// `a4t eval depth [--inputs predicted] --boundary-weight on|off` (README "The
    /// pipeline").
    pub boundary_damping: Option<bool>,
}

impl MultistepParams {
    /// B_p as a4t's solves use it ([`MultistepParams::boundary_damping`]).
    pub(crate) fn solve_boundary_weight<'a>(
        &self,
        weight: &'a Image<f32, 1>,
    ) -> Option<&'a Image<f32, 1>> {
        (self.boundary_damping != Some(false)).then_some(weight)
    }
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
            silhouette_extent_m: Some(0.25),
            footprint_margin_m: Some(0.03),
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
            boundary_damping: None,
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

/// What the steps of one object have established so far, in the crop.
struct StepState {
    /// The crop's depth: the surround's reliable depth, then every object pixel a step
    /// solved.
    depth: Vec<f32>,
    /// Object pixels solved by an earlier step.
    solved: Vec<bool>,
    /// Pixels solved only by a fallback attempt (weakly anchored): not used as rim points.
    weak: Vec<bool>,
}

impl StepState {
    fn new(depth: Vec<f32>) -> Self {
        let n = depth.len();
        Self {
            depth,
            solved: vec![false; n],
            weak: vec![false; n],
        }
    }

    /// `target` with every object pixel not solved yet added.
    fn with_unsolved(&self, mut target: Vec<bool>, object: &[bool]) -> Vec<bool> {
        for (p, t) in target.iter_mut().enumerate() {
            *t |= object[p] && !self.solved[p];
        }
        target
    }

    /// A step's observation: the depth known so far, without the target and without the
    /// object pixels no step has solved yet.
    fn observation(&self, target: &[bool], object: &[bool]) -> Vec<f32> {
        let mut obs = self.depth.clone();
        for (p, o) in obs.iter_mut().enumerate() {
            if target[p] || (object[p] && !self.solved[p]) {
                *o = 0.0;
            }
        }
        obs
    }
}

/// The planned steps ([`plan_steps`]), plus a last fill step when object pixels outside
/// every region (unlabelled) would otherwise be left out, or a one-step solve when nothing
/// was planned.
fn plan_with_a_last_step_for_the_rest(
    graph: &RegionGraph,
    params: &RegionParams,
    object: &[bool],
) -> Vec<PlannedStep> {
    let mut plan = plan_steps(graph, params);
    let mut in_region = vec![false; object.len()];
    for r in &graph.regions {
        for &p in &r.pixels {
            in_region[p] = true;
        }
    }
    let unlabelled = (0..object.len()).any(|p| object[p] && !in_region[p]);
    let last_covers_the_rest = plan
        .last()
        .is_some_and(|s| s.kind == StepKind::Fill || s.kind == StepKind::OneStep);
    if plan.is_empty() || (unlabelled && !last_covers_the_rest) {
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
    plan
}

/// The pixels of `regions`, as a mask of the crop's `n` pixels.
fn pixels_of(graph: &RegionGraph, regions: &[usize], n: usize) -> Vec<bool> {
    let mut mask = vec![false; n];
    for &r in regions {
        for &p in &graph.regions[r].pixels {
            mask[p] = true;
        }
    }
    mask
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
    let bad = |reason: String| ev.error(reason);
    ev.check_sizes()?;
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
    let plan = plan_with_a_last_step_for_the_rest(&graph, &params.regions, &object);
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
    let mut state = StepState::new(observed.as_slice().to_vec());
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
    // How far behind the object a neighbour must be to be past its silhouette: a
    // container's depth extent behind its nearest readings, or behind its footprint on
    // the table, whichever is nearer.
    let behind_front = params
        .silhouette_extent_m
        .zip(object_front_depth(ev, params, table.as_ref()))
        .map(|(extent, front)| front as f64 + extent);
    let behind_footprint = params
        .footprint_margin_m
        .and_then(|m| object_footprint_far_depth(ev, table.as_ref(), m));
    let behind = match (behind_front, behind_footprint) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    };
    let aff_of = |rs: &[usize]| -> Vec<Affordance> {
        rs.iter().map(|&r| graph.regions[r].affordance).collect()
    };

    let mut steps = Vec::new();
    let last = plan.len() - 1;
    for (si, step) in plan.iter().enumerate() {
        let target = match step.kind {
            StepKind::OneStep => object.clone(),
            _ => pixels_of(&graph, &step.targets, n),
        };
        // Whatever is still unsolved (unlabelled pixels, failed steps) goes last.
        let target = if si == last {
            state.with_unsolved(target, &object)
        } else {
            target
        };
        let mut obs = state.observation(&target, &object);
        // The rim plane: observations on the target's boundary away from the rim.
        let rim = if step.kind == StepKind::RimPlane && params.use_rim_plane {
            let source = pixels_of(&graph, &step.sources, n);
            rim::observe(
                ev,
                params,
                table_n,
                (&target, &source, &occl),
                &state,
                &mut obs,
            )
        } else {
            rim::RimObservations::default()
        };
        // Pixels left out of this step: pinned or hole pixels across an occlusion
        // boundary from a target pixel (module doc).
        let cut = if params.cut_occlusion_links {
            let mut cut = occlusion_cut(&target, &occl, w, h);
            if let Some(far) = behind {
                cut_behind_the_object(&mut cut, &target, &obs, far, (w, h));
            }
            cut
        } else {
            vec![false; n]
        };
        let solved = attempts::solve_step(
            ev,
            params,
            table.as_ref(),
            (&target, &cut),
            &obs,
            &mut state,
        )?;
        let note = solved.note.or(rim.note);
        let (obs_map, solve_mask) = match solved.first_view {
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
            depth: DepthMap::try_new(size, state.depth.clone()).map_err(|e| bad(e.to_string()))?,
            plane: rim.plane,
            rim_points: rim.rim_points,
            plane_observations: rim.plane_observations,
            note,
        });
    }
    let unsolved_px = (0..n).filter(|&p| object[p] && !state.solved[p]).count();
    let mut depth = state.depth;
    for p in 0..n {
        if object[p] && !state.solved[p] {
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
            boundary_weight: params.solve_boundary_weight(&prepared.boundary_weight),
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
        boundary_weight: params.solve_boundary_weight(&prepared.boundary_weight),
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
