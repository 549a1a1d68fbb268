//! The frame panel a person reads at a glance: captioned tiles — RGB with the detections
//! (and a result's pick, pour and stack poses as axes), the affordance map (and the true
//! one when the frame has it), the boundary labels the reconstruction used, raw depth,
//! completed depth, and, with ground truth, the true depth and the error of the completed
//! depth — with a depth colour bar in metres (one range for every depth tile) and an error
//! bar in centimetres.

use crate::perception::{GroundTruth, Perception, ReconstructionMaps};
use crate::result::FrameResult;
use a4t_core::pose::{add, scale};
use a4t_core::{DepthMap, ImageSize, Intrinsics, LabelMap, RgbImage, RgbdFrame};
use a4t_manip::FrameProposals;
use a4t_viz::{
    DepthColours, ErrorColours, Panel, affordance_colour, boundary_colour, draw_line,
    draw_rect_outline, draw_text, instance_colour, overlay_labels, text_height, text_width,
};

/// Tiles are shown at most this wide (frames are shrunk by an integer factor to fit).
const MAX_TILE_WIDTH: usize = 480;
/// The error tile's brightest colour, metres.
const MAX_ERROR_M: f64 = 0.05;
/// Length of a drawn pose axis, metres.
const AXIS_LENGTH_M: f64 = 0.05;
/// Axis colours x, y, z: red, green, blue (as the paper's figure).
const AXIS_COLOURS: [[u8; 3]; 3] = [[230, 30, 30], [30, 200, 30], [40, 80, 255]];

/// The frame shrunk by an integer factor to at most [`MAX_TILE_WIDTH`] (nearest pixel).
fn tile_size(size: ImageSize) -> ImageSize {
    let f = size.width.div_ceil(MAX_TILE_WIDTH).max(1);
    ImageSize::new((size.width / f).max(1), (size.height / f).max(1))
}

/// The affordance map over the RGB image.
fn affordance_tile(rgb: &RgbImage, labels: &LabelMap, size: ImageSize) -> RgbImage {
    let base = rgb.resize_nearest(size);
    let labels = labels.resize_nearest(size);
    overlay_labels(&base, &labels, affordance_colour, 0.7).unwrap_or(base)
}

/// The boundary labels the reconstruction used (occlusion, contact) over the RGB image;
/// the downsizing keeps every label pixel of the tile's nearest samples only, so thin bands
/// may show broken.
fn boundary_tile(rgb: &RgbImage, labels: &LabelMap, size: ImageSize) -> RgbImage {
    let base = rgb.resize_nearest(size);
    let labels = labels.resize_nearest(size);
    overlay_labels(&base, &labels, boundary_colour, 0.8).unwrap_or(base)
}

/// Colour of glass without an affordance (the glass network's) in the reconstruction tile.
const GLASS_COLOUR: [u8; 3] = [0, 220, 230];

/// The glass the reconstruction fills over the RGB image: its affordances, and
/// [`GLASS_COLOUR`] where it has none.
fn reconstruction_tile(rgb: &RgbImage, maps: &ReconstructionMaps, size: ImageSize) -> RgbImage {
    let base = rgb.resize_nearest(size);
    let labels = LabelMap::from_fn(maps.instances.size(), |y, x| {
        [
            match (maps.instances.get(y, x), maps.affordance.get(y, x)) {
                (0, _) => 0,
                (_, 0) => 4,
                (_, a) => a,
            },
        ]
    })
    .resize_nearest(size);
    let palette = |k: u8| {
        if k == 4 {
            GLASS_COLOUR
        } else {
            affordance_colour(k)
        }
    };
    overlay_labels(&base, &labels, palette, 0.7).unwrap_or(base)
}

/// The RGB image with each object's box, its instance id and its score.
fn detection_tile(frame: &RgbdFrame, perception: &Perception, size: ImageSize) -> RgbImage {
    let mut img = frame.rgb.resize_nearest(size);
    let (sx, sy) = (
        size.width as f32 / frame.rgb.width().max(1) as f32,
        size.height as f32 / frame.rgb.height().max(1) as f32,
    );
    for d in &perception.objects.detections {
        let c = instance_colour(d.instance_id);
        let [x1, y1, x2, y2] = d.box_xyxy;
        let (x, y) = ((x1 * sx).round() as i64, (y1 * sy).round() as i64);
        let (w, h) = (
            ((x2 - x1) * sx).round() as i64,
            ((y2 - y1) * sy).round() as i64,
        );
        draw_rect_outline(&mut img, x, y, w.max(1), h.max(1), 2, c);
        let label = format!("{} {:.2}", d.instance_id, d.score);
        let (tw, th) = (text_width(&label, 1) as i64 + 2, text_height(1) as i64 + 2);
        let ty = if y >= th { y - th } else { y };
        a4t_viz::fill_rect(&mut img, x, ty, tw, th, c);
        draw_text(&mut img, x + 1, ty + 1, &label, 1, [255, 255, 255]);
    }
    img
}

/// Draws each proposed pose as its three axes, [`AXIS_LENGTH_M`] long, projected with
/// the frame's intrinsics and scaled to the tile.
fn draw_poses(img: &mut RgbImage, k: &Intrinsics, proposals: &FrameProposals) {
    let (sx, sy) = (
        img.width() as f64 / k.width.max(1) as f64,
        img.height() as f64 / k.height.max(1) as f64,
    );
    let pixel = |p: [f64; 3]| -> Option<(i64, i64)> {
        let (u, v) = k.project(p)?;
        let (x, y) = ((u * sx).round(), (v * sy).round());
        (x.abs() < 1e6 && y.abs() < 1e6).then_some((x as i64, y as i64))
    };
    for (_, _, pose) in proposals.poses() {
        let t = pose.translation_m;
        let Some(origin) = pixel(t) else { continue };
        for (axis, colour) in AXIS_COLOURS.iter().enumerate() {
            if let Some(end) = pixel(add(t, scale(pose.axis(axis), AXIS_LENGTH_M))) {
                draw_line(img, origin, end, 2, *colour);
            }
        }
    }
}

/// The panel of a pipeline result: [`render_frame_panel`] with the result's pick, pour
/// and stack poses drawn as axes over the RGB.
pub fn render_result_panel(
    frame: &RgbdFrame,
    result: &FrameResult,
    truth: Option<&GroundTruth>,
) -> RgbImage {
    render(
        frame,
        &result.perception,
        &result.depth,
        truth,
        Some(&result.proposals),
    )
}

/// Renders the panel of one frame; `depth` is the completed depth.
pub fn render_frame_panel(
    frame: &RgbdFrame,
    perception: &Perception,
    depth: &DepthMap,
    truth: Option<&GroundTruth>,
) -> RgbImage {
    render(frame, perception, depth, truth, None)
}

fn render(
    frame: &RgbdFrame,
    perception: &Perception,
    depth: &DepthMap,
    truth: Option<&GroundTruth>,
    proposals: Option<&FrameProposals>,
) -> RgbImage {
    let size = tile_size(frame.rgb.size());
    let mut detections = detection_tile(frame, perception, size);
    if let Some(p) = proposals {
        draw_poses(&mut detections, &frame.intrinsics, p);
    }
    let gt = truth
        .and_then(|t| t.depth.as_ref())
        .filter(|g| g.size() == depth.size());
    let mut ranged: Vec<&DepthMap> = vec![depth];
    ranged.extend(gt);
    let colours = DepthColours::from_percentiles(&ranged, 2, 98);
    let small = |d: &DepthMap| colours.render(&d.resize_nearest(size));
    let sources = &perception.sources;
    let n = perception.objects.detections.len();
    let has_aff = truth
        .and_then(|t| t.affordance.as_ref())
        .is_some_and(|a| a.size() == frame.rgb.size());
    let region = perception.objects.reconstruction.as_ref();
    // Two rows: RGB, affordances (reconstructed region, true ones), boundaries, raw,
    // completed (true depth, error).
    let tiles =
        5 + usize::from(region.is_some()) + usize::from(has_aff) + 2 * usize::from(gt.is_some());
    let mut panel = Panel::new(tiles.div_ceil(2))
        .title(&format!(
            "{} object(s); normals: {}, boundaries: {}, objects: {}",
            n, sources.normals, sources.boundaries, sources.objects
        ))
        .tile(
            &format!("RGB + detections ({})", sources.objects),
            detections,
        )
        .tile(
            &format!("affordances ({})", sources.objects),
            affordance_tile(&frame.rgb, &perception.objects.affordance, size),
        );
    if let Some(r) = region {
        panel = panel.tile(
            "glass reconstructed (all sources)",
            reconstruction_tile(&frame.rgb, r, size),
        );
    }
    if let Some(aff) = truth
        .and_then(|t| t.affordance.as_ref())
        .filter(|a| a.size() == frame.rgb.size())
    {
        panel = panel.tile(
            "affordances (ground truth)",
            affordance_tile(&frame.rgb, aff, size),
        );
    }
    panel = panel
        .tile(
            &format!("boundaries ({})", sources.boundaries),
            boundary_tile(&frame.rgb, &perception.boundaries.labels, size),
        )
        .tile("raw depth", small(&frame.depth))
        .tile("completed depth", small(depth));
    if let Some(g) = gt {
        let errors = ErrorColours::new(MAX_ERROR_M);
        let err = errors
            .render(&depth.resize_nearest(size), &g.resize_nearest(size))
            .unwrap_or_else(|_| RgbImage::filled(size, 0));
        panel = panel
            .tile("ground-truth depth", small(g))
            .tile("|completed - true|", err)
            .colour_bar(errors.colour_bar("|error|"));
    }
    panel
        .colour_bar(colours.colour_bar("depth"))
        .note(&format!(
            "affordances: blue contain, green wrap-grasp, red support, cyan glass without one; \
             boundaries: yellow occlusion, magenta contact; depth black = missing; \
             box label: instance id and score{}",
            if proposals.is_some() {
                "; pick, pour, stack poses: axes x red, y green, z blue (5 cm)"
            } else {
                ""
            }
        ))
        .render()
}
