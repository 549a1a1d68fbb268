//! The generator's configuration (`configs/synth.toml` holds every default, commented).
//!
//! Every section denies unknown keys and defaults every missing key, so an experiment's
//! file holds only what it changes. Ranges are `[min, max]`, drawn uniformly per scene.

use crate::SynthError;
use a4t_core::labels::ObjectKind;
use a4t_io::config::ConfigError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The only configuration version this build reads.
pub const CONFIG_VERSION: u32 = 1;

/// Everything the generator can be told.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SynthConfig {
    /// Configuration format version ([`CONFIG_VERSION`]).
    pub version: u32,
    /// Output image size.
    pub image: ImageConfig,
    /// Camera placement.
    pub camera: CameraConfig,
    /// Scene content.
    pub scene: SceneConfig,
    /// The room around the table: walls, floor, ceiling, window.
    pub room: RoomConfig,
    /// What lights the scene: point lights, ambient, ceiling and window radiance.
    pub lights: LightsConfig,
    /// Surface textures of the room and the containers' absorption.
    pub materials: MaterialsConfig,
    /// Opaque boxes and cylinders on the table (none by default).
    pub distractors: DistractorsConfig,
    /// Ray tracer.
    pub render: RenderConfig,
    /// Active-stereo sensor model.
    pub sensor: SensorConfig,
    /// Label rules.
    pub labels: LabelConfig,
    /// What is written.
    pub output: OutputConfig,
}

/// Output image size; the intrinsics are D415-like (1280x720, fx = 920) scaled to it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImageConfig {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
}

/// Camera placement around the objects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Angle of the optical axis below the horizontal, degrees.
    pub elevation_deg: [f64; 2],
    /// Distance from the camera to the look-at point, metres.
    pub distance_m: [f64; 2],
    /// Random offset of the look-at point from the objects' centre, metres.
    pub look_at_jitter_m: f64,
    /// Largest roll about the optical axis, degrees.
    pub max_roll_deg: f64,
    /// Height of the look-at point above the table as a fraction of the containers' mean
    /// height (before the jitter, which may not take it below the table).
    pub look_at_height_fraction: f64,
}

/// What stands on the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneConfig {
    /// Number of containers per scene.
    pub objects: [u32; 2],
    /// Kinds to draw from (uniformly).
    pub kinds: Vec<ObjectKind>,
    /// Container centres lie within this radius of the table origin, metres.
    pub placement_radius_m: f64,
    /// Smallest gap between two containers' footprints, metres.
    pub min_gap_m: f64,
    /// Factor on every container dimension.
    pub size_scale: [f64; 2],
    /// Probability that a (non-disposable) container is plastic rather than glass.
    pub plastic_fraction: f64,
    /// Half width of the table top along x, metres.
    pub table_half_x_m: [f64; 2],
    /// Half depth of the table top along y, metres.
    pub table_half_y_m: [f64; 2],
}

/// The room: a box around the table, `|x| ≤ rx, |y| ≤ ry, z_floor ≤ z ≤ z_ceiling`, with a
/// bright window on the wall `x = +rx`. Every range is drawn once per scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoomConfig {
    /// Room half extent beyond the table's half extent along x (`rx − hx`), metres.
    pub margin_x_m: [f64; 2],
    /// Room half extent beyond the table's half extent along y (`ry − hy`), metres.
    pub margin_y_m: [f64; 2],
    /// Depth of the floor below the table top (`−z_floor`), metres.
    pub floor_depth_m: [f64; 2],
    /// Height of the ceiling above the table top, metres.
    pub ceiling_height_m: [f64; 2],
    /// Start of the window along y as a fraction of `ry` (the window's lower y edge is
    /// drawn in `[ry·min, ry·max]`), unitless.
    pub window_y_start_fraction: [f64; 2],
    /// Width of the window along y, metres.
    pub window_width_m: [f64; 2],
    /// Height of the window's lower edge above the table top, metres.
    pub window_bottom_m: [f64; 2],
    /// Height of the window's upper edge above the table top, metres.
    pub window_top_m: [f64; 2],
}

/// Opaque distractors on the table around the containers ([`crate::distractor`]): boxes
/// and upright cylinders with their own textures. None by default, so the default
/// datasets stay as they were; training sets for real frames turn them on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DistractorsConfig {
    /// How many per scene.
    pub count: [u32; 2],
    /// Distance of a distractor's centre from the table's origin, metres.
    pub placement_radius_m: [f64; 2],
    /// Probability that a distractor is a box (else a cylinder).
    pub box_fraction: f64,
    /// A box's half extent along each of its two horizontal axes, metres.
    pub box_half_m: [f64; 2],
    /// A cylinder's radius, metres.
    pub cylinder_radius_m: [f64; 2],
    /// Height, metres.
    pub height_m: [f64; 2],
    /// Base albedo per channel (r, g, b), jittered by the texture as `[materials]` says.
    pub colour: [[f64; 2]; 3],
}

impl Default for DistractorsConfig {
    fn default() -> Self {
        Self {
            count: [0, 0],
            placement_radius_m: [0.12, 0.35],
            box_fraction: 0.5,
            box_half_m: [0.02, 0.07],
            cylinder_radius_m: [0.015, 0.05],
            height_m: [0.01, 0.12],
            colour: [[0.02, 0.9], [0.02, 0.9], [0.02, 0.9]],
        }
    }
}

/// What lights the scene: point lights (their count is `render.lights`), a uniform ambient
/// term and the emissive ceiling and window. Radiances and intensities are linear RGB
/// before exposure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LightsConfig {
    /// Point light position along x, table frame, metres (per light).
    pub position_x_m: [f64; 2],
    /// Point light position along y, table frame, metres (per light).
    pub position_y_m: [f64; 2],
    /// Point light height above the table top, metres (per light).
    pub height_m: [f64; 2],
    /// Point light intensity factor (irradiance at 1 m), per light; the intensity is
    /// `factor / n_lights · intensity_gain`, so the total stays alike for any count.
    pub intensity: [f64; 2],
    /// Gain on the shared intensity above, unitless.
    pub intensity_gain: f64,
    /// Colour temperature shift w of a point light: its colour is `(1 + w, 1, 1 − w)`
    /// (positive is warm), unitless, per light.
    pub warmth: [f64; 2],
    /// Ambient irradiance factor, unitless, per scene.
    pub ambient: [f64; 2],
    /// Radiance of the (grey) emissive ceiling, per scene.
    pub ceiling_radiance: [f64; 2],
    /// Radiance of the window, per scene (times `window_tint`).
    pub window_radiance: [f64; 2],
    /// Colour of the window's radiance, linear RGB factors.
    pub window_tint: [f64; 3],
}

/// Textures of the table, floor and walls (one of four procedural families each: wood,
/// tiles, fractal noise, stripes; walls are never wood) and the containers' absorption.
/// Colours are linear RGB albedos; `[[min, max]; 3]` ranges are drawn per channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MaterialsConfig {
    /// Base colour of the table texture, per channel (r, g, b) range.
    pub table_colour: [[f64; 2]; 3],
    /// Base grey of the floor texture.
    pub floor_grey: [f64; 2],
    /// Base colour of the wall texture, per channel (r, g, b) range.
    pub wall_colour: [[f64; 2]; 3],
    /// Factor on each channel of a base colour, drawn per channel, unitless.
    pub colour_jitter: [f64; 2],
    /// Largest albedo of a channel after the jitter.
    pub max_albedo: f64,
    /// A texture's second colour is the base colour times this (then jittered), unitless.
    pub second_colour_dim: [f64; 2],
    /// Light colour of wood.
    pub wood_light: [f64; 3],
    /// Factor on `wood_light`, unitless.
    pub wood_light_scale: [f64; 2],
    /// Dark colour of wood.
    pub wood_dark: [f64; 3],
    /// Factor on `wood_dark`, unitless.
    pub wood_dark_scale: [f64; 2],
    /// Wood rings per metre.
    pub wood_rings_per_m: [f64; 2],
    /// Grey of the grout between tiles.
    pub tile_grout_grey: [f64; 2],
    /// Tile size, metres.
    pub tile_size_m: [f64; 2],
    /// Features per metre of the fractal noise texture.
    pub noise_features_per_m: [f64; 2],
    /// Stripes per metre.
    pub stripes_per_m: [f64; 2],
    /// Absorption coefficient of glass, per metre, linear RGB (Beer–Lambert; soda-lime
    /// glass: iron gives a faint green-blue, more red absorbed).
    pub glass_absorption_per_m: [f64; 3],
    /// Absorption coefficient of plastic, per metre, linear RGB.
    pub plastic_absorption_per_m: [f64; 3],
    /// Factor on a container's absorption, per object, unitless.
    pub absorption_scale: [f64; 2],
}

/// Ray tracer settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderConfig {
    /// Longest refraction chain followed through glass (interfaces).
    pub max_bounces: u32,
    /// Depth of the reflection tree: 1 traces the reflection at the first glass hit fully
    /// and shades deeper reflections from the room without objects.
    pub reflection_bounces: u32,
    /// Number of point lights.
    pub lights: [u32; 2],
    /// Index of refraction of glass.
    pub glass_ior: f64,
    /// Index of refraction of plastic (PET / PMMA ≈ 1.49).
    pub plastic_ior: f64,
    /// Exposure factor before tone mapping.
    pub exposure: [f64; 2],
    /// Mesh points per full turn of a round section.
    pub mesh_segments: u32,
}

/// Active-stereo depth sensor model (D4xx-like; see `sensor` module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Stereo baseline, metres (D415/D435: 55 mm).
    pub baseline_m: f64,
    /// RMS subpixel disparity error (D4xx ≈ 0.08 px).
    pub subpixel_rms: f64,
    /// No depth nearer than this, metres.
    pub min_range_m: f64,
    /// No depth farther than this, metres.
    pub max_range_m: f64,
    /// Per-scene base probability that an interior transparent pixel has no depth.
    pub transparent_missing: [f64; 2],
    /// Increase of that probability per unit Fresnel reflectance at the first hit.
    pub fresnel_gain: f64,
    /// Increase per 10 px of lateral shift of the refracted background point.
    pub distortion_gain: f64,
    /// Per-scene probability that a transparent pixel returns its own surface
    /// (dust, prints, scratches give the stereo matcher texture).
    pub surface_return: [f64; 2],
    /// Per-scene probability that a transparent pixel reads the container's far wall
    /// (where the refracted path leaves the object), else the background behind it.
    pub back_wall_return: [f64; 2],
    /// Per-scene layer mixing m of readings behind the front surface: the matcher's window
    /// holds the dots the front surface reflects together with the pattern seen through it,
    /// so its disparity lies between the two layers, depth = z_front + m·(z_behind − z_front)
    /// (mixed-pixel effect of window-based stereo; calibrated so the median too-deep error
    /// falls in the D435 range of DESIGN.md, 2.3–5.6 cm).
    pub layer_mix: [f64; 2],
    /// Extra depth noise of such surface returns, metres (RMS).
    pub surface_noise_m: f64,
    /// Width of the band inside object edges, pixels.
    pub edge_band_px: u32,
    /// Missing probability in the edge band relative to the interior.
    pub edge_missing_factor: f64,
    /// Correlation length of the missing blobs, pixels at 640x360 (scaled with width).
    pub blob_px: f64,
    /// Per-scene dropout rate of opaque surfaces (dark, low-texture regions).
    pub opaque_missing: [f64; 2],
    /// Probability of a dropout next to a depth edge (jump > 2 cm).
    pub edge_dropout_probability: f64,
    /// Invalidate pixels the right imager cannot see (stereo occlusion shadow).
    pub use_stereo_shadow: bool,
    /// Surfaces seen at an incidence with cosine below this return nothing.
    pub grazing_cos_min: f64,
}

/// Label rules (see the crate docs for their exact meaning).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LabelConfig {
    /// Support band: outer surface below `base_thickness + fraction · height`.
    pub support_band_fraction: f64,
    /// Contact edge: mask-edge pixels whose 3D point is within this of the table, metres.
    pub contact_tolerance_m: f64,
    /// Occlusion boundary: a 4-neighbour farther by more than this, metres.
    pub occlusion_jump_m: f64,
    /// Boundary thickness: dilation radius in pixels (ClearGrasp draws thick outlines).
    pub boundary_dilation_px: u32,
}

/// What is written per scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Write `preview.png`.
    pub write_preview: bool,
    /// `depth_raw.png` units per metre (4000 = 0.25 mm, as ClearGrasp's depth2depth input).
    pub raw_depth_units_per_m: f64,
}

impl Default for SynthConfig {
    fn default() -> Self {
        Self {
            version: CONFIG_VERSION,
            image: ImageConfig::default(),
            camera: CameraConfig::default(),
            scene: SceneConfig::default(),
            room: RoomConfig::default(),
            lights: LightsConfig::default(),
            materials: MaterialsConfig::default(),
            distractors: DistractorsConfig::default(),
            render: RenderConfig::default(),
            sensor: SensorConfig::default(),
            labels: LabelConfig::default(),
            output: OutputConfig::default(),
        }
    }
}

impl Default for ImageConfig {
    fn default() -> Self {
        Self {
            width: 640,
            height: 360,
        }
    }
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            elevation_deg: [20.0, 60.0],
            distance_m: [0.4, 0.7],
            look_at_jitter_m: 0.03,
            max_roll_deg: 3.0,
            look_at_height_fraction: 0.4,
        }
    }
}

impl Default for SceneConfig {
    fn default() -> Self {
        Self {
            objects: [1, 4],
            kinds: ObjectKind::ALL.to_vec(),
            placement_radius_m: 0.12,
            min_gap_m: 0.01,
            size_scale: [0.9, 1.1],
            plastic_fraction: 0.3,
            table_half_x_m: [0.6, 1.0],
            table_half_y_m: [0.45, 0.8],
        }
    }
}

impl Default for RoomConfig {
    fn default() -> Self {
        Self {
            margin_x_m: [0.8, 2.0],
            margin_y_m: [0.8, 2.0],
            floor_depth_m: [0.7, 0.8],
            ceiling_height_m: [1.6, 2.2],
            window_y_start_fraction: [-0.6, 0.3],
            window_width_m: [0.6, 1.4],
            window_bottom_m: [0.1, 0.4],
            window_top_m: [0.9, 1.4],
        }
    }
}

impl Default for LightsConfig {
    fn default() -> Self {
        Self {
            position_x_m: [-0.9, 0.9],
            position_y_m: [-0.9, 0.9],
            height_m: [0.5, 1.3],
            intensity: [0.5, 1.1],
            intensity_gain: 1.6,
            warmth: [-0.15, 0.15],
            ambient: [0.15, 0.35],
            ceiling_radiance: [0.4, 1.0],
            window_radiance: [2.0, 5.0],
            window_tint: [1.0, 1.0, 1.05],
        }
    }
}

impl Default for MaterialsConfig {
    fn default() -> Self {
        Self {
            table_colour: [[0.2, 0.7], [0.2, 0.6], [0.15, 0.5]],
            floor_grey: [0.1, 0.4],
            wall_colour: [[0.4, 0.8], [0.4, 0.8], [0.4, 0.8]],
            colour_jitter: [0.7, 1.3],
            max_albedo: 0.9,
            second_colour_dim: [0.3, 0.7],
            wood_light: [0.55, 0.36, 0.2],
            wood_light_scale: [0.7, 1.2],
            wood_dark: [0.3, 0.17, 0.08],
            wood_dark_scale: [0.6, 1.1],
            wood_rings_per_m: [15.0, 40.0],
            tile_grout_grey: [0.2, 0.8],
            tile_size_m: [0.03, 0.15],
            noise_features_per_m: [5.0, 40.0],
            stripes_per_m: [5.0, 30.0],
            glass_absorption_per_m: [3.0, 0.9, 1.8],
            plastic_absorption_per_m: [0.6, 0.5, 0.4],
            absorption_scale: [0.5, 1.5],
        }
    }
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self {
            max_bounces: 12,
            reflection_bounces: 1,
            lights: [1, 3],
            glass_ior: 1.5,
            plastic_ior: 1.49,
            exposure: [0.85, 1.15],
            mesh_segments: 64,
        }
    }
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            baseline_m: 0.055,
            subpixel_rms: 0.08,
            min_range_m: 0.2,
            max_range_m: 4.0,
            transparent_missing: [0.25, 0.8],
            fresnel_gain: 1.5,
            distortion_gain: 0.5,
            surface_return: [0.02, 0.15],
            back_wall_return: [0.6, 0.95],
            layer_mix: [0.45, 1.0],
            surface_noise_m: 0.002,
            edge_band_px: 4,
            edge_missing_factor: 0.5,
            blob_px: 3.0,
            opaque_missing: [0.01, 0.2],
            edge_dropout_probability: 0.5,
            use_stereo_shadow: true,
            grazing_cos_min: 0.1,
        }
    }
}

impl Default for LabelConfig {
    fn default() -> Self {
        Self {
            support_band_fraction: 0.1,
            contact_tolerance_m: 0.005,
            occlusion_jump_m: 0.01,
            boundary_dilation_px: 1,
        }
    }
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            write_preview: true,
            raw_depth_units_per_m: 4000.0,
        }
    }
}

impl SynthConfig {
    /// Reads a TOML file (unknown keys and bad types are errors naming the file and key)
    /// and validates it.
    pub fn load(path: &Path) -> Result<Self, SynthError> {
        let cfg: SynthConfig = a4t_io::config::load_toml(path)?;
        cfg.validate(&path.display().to_string())?;
        Ok(cfg)
    }

    /// Parses and validates TOML text; `source_name` names it in errors.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Self, SynthError> {
        let cfg: SynthConfig = a4t_io::config::parse_toml(text, source_name)?;
        cfg.validate(source_name)?;
        Ok(cfg)
    }

    /// Checks every value; the error names the key.
    pub fn validate(&self, source_name: &str) -> Result<(), SynthError> {
        let bad =
            |key: &str, reason: String| Err(ConfigError::value(source_name, key, reason).into());
        if self.version != CONFIG_VERSION {
            return bad(
                "version",
                format!(
                    "is {}, this build reads version {CONFIG_VERSION}",
                    self.version
                ),
            );
        }
        for (key, v) in [
            ("image.width", self.image.width),
            ("image.height", self.image.height),
        ] {
            if !(8..=8192).contains(&v) {
                return bad(key, format!("= {v} must be within 8..=8192 pixels"));
            }
        }
        let range = |key: &str, r: [f64; 2], lo: f64, hi: f64| -> Result<(), SynthError> {
            if !(r[0].is_finite() && r[1].is_finite() && r[0] <= r[1] && r[0] >= lo && r[1] <= hi) {
                return bad(
                    key,
                    format!(
                        "= [{}, {}] must be [min, max] with {lo} ≤ min ≤ max ≤ {hi}",
                        r[0], r[1]
                    ),
                );
            }
            Ok(())
        };
        let scalar = |key: &str, v: f64, lo: f64, hi: f64| range(key, [v, v], lo, hi);
        range("camera.elevation_deg", self.camera.elevation_deg, 5.0, 89.0)?;
        range("camera.distance_m", self.camera.distance_m, 0.25, 3.0)?;
        scalar(
            "camera.look_at_jitter_m",
            self.camera.look_at_jitter_m,
            0.0,
            0.5,
        )?;
        scalar("camera.max_roll_deg", self.camera.max_roll_deg, 0.0, 45.0)?;
        scalar(
            "camera.look_at_height_fraction",
            self.camera.look_at_height_fraction,
            0.0,
            1.0,
        )?;
        let o = self.scene.objects;
        if !(o[0] >= 1 && o[0] <= o[1] && o[1] <= 8) {
            return bad(
                "scene.objects",
                format!(
                    "= [{}, {}] must be [min, max] with 1 ≤ min ≤ max ≤ 8",
                    o[0], o[1]
                ),
            );
        }
        if self.scene.kinds.is_empty() {
            return bad("scene.kinds", "must list at least one kind".into());
        }
        scalar(
            "scene.placement_radius_m",
            self.scene.placement_radius_m,
            0.0,
            1.0,
        )?;
        scalar("scene.min_gap_m", self.scene.min_gap_m, 0.0, 0.2)?;
        range("scene.size_scale", self.scene.size_scale, 0.2, 5.0)?;
        scalar(
            "scene.plastic_fraction",
            self.scene.plastic_fraction,
            0.0,
            1.0,
        )?;
        range("scene.table_half_x_m", self.scene.table_half_x_m, 0.2, 5.0)?;
        range("scene.table_half_y_m", self.scene.table_half_y_m, 0.2, 5.0)?;
        let dc = &self.distractors;
        if !(dc.count[0] <= dc.count[1] && dc.count[1] <= 16) {
            return bad(
                "distractors.count",
                format!(
                    "= [{}, {}] must be [min, max] with min ≤ max ≤ 16",
                    dc.count[0], dc.count[1]
                ),
            );
        }
        range(
            "distractors.placement_radius_m",
            dc.placement_radius_m,
            0.0,
            5.0,
        )?;
        scalar("distractors.box_fraction", dc.box_fraction, 0.0, 1.0)?;
        range("distractors.box_half_m", dc.box_half_m, 0.002, 1.0)?;
        range(
            "distractors.cylinder_radius_m",
            dc.cylinder_radius_m,
            0.002,
            1.0,
        )?;
        range("distractors.height_m", dc.height_m, 0.002, 2.0)?;
        for (k, c) in dc.colour.iter().enumerate() {
            range(
                [
                    "distractors.colour[r]",
                    "distractors.colour[g]",
                    "distractors.colour[b]",
                ][k],
                *c,
                0.0,
                1.0,
            )?;
        }
        let rm = &self.room;
        range("room.margin_x_m", rm.margin_x_m, 0.05, 10.0)?;
        range("room.margin_y_m", rm.margin_y_m, 0.05, 10.0)?;
        range("room.floor_depth_m", rm.floor_depth_m, 0.05, 10.0)?;
        range("room.ceiling_height_m", rm.ceiling_height_m, 0.2, 10.0)?;
        range(
            "room.window_y_start_fraction",
            rm.window_y_start_fraction,
            -1.0,
            1.0,
        )?;
        range("room.window_width_m", rm.window_width_m, 0.0, 10.0)?;
        range("room.window_bottom_m", rm.window_bottom_m, 0.0, 10.0)?;
        range("room.window_top_m", rm.window_top_m, 0.0, 10.0)?;
        if rm.window_bottom_m[1] > rm.window_top_m[0] {
            return bad(
                "room.window_bottom_m",
                format!(
                    "= [{}, {}] must lie below room.window_top_m = [{}, {}]",
                    rm.window_bottom_m[0],
                    rm.window_bottom_m[1],
                    rm.window_top_m[0],
                    rm.window_top_m[1]
                ),
            );
        }
        let triple = |key: &str, c: [f64; 3], lo: f64, hi: f64| -> Result<(), SynthError> {
            if !c.iter().all(|v| v.is_finite() && (lo..=hi).contains(v)) {
                return bad(
                    key,
                    format!(
                        "= [{}, {}, {}] must be three values (r, g, b) within {lo}..={hi}",
                        c[0], c[1], c[2]
                    ),
                );
            }
            Ok(())
        };
        let li = &self.lights;
        range("lights.position_x_m", li.position_x_m, -10.0, 10.0)?;
        range("lights.position_y_m", li.position_y_m, -10.0, 10.0)?;
        range("lights.height_m", li.height_m, 0.0, 10.0)?;
        if li.height_m[1] >= rm.ceiling_height_m[0] {
            return bad(
                "lights.height_m",
                format!(
                    "= [{}, {}] must lie below room.ceiling_height_m = [{}, {}]",
                    li.height_m[0], li.height_m[1], rm.ceiling_height_m[0], rm.ceiling_height_m[1]
                ),
            );
        }
        range("lights.intensity", li.intensity, 0.0, 100.0)?;
        scalar("lights.intensity_gain", li.intensity_gain, 0.0, 100.0)?;
        range("lights.warmth", li.warmth, -1.0, 1.0)?;
        range("lights.ambient", li.ambient, 0.0, 10.0)?;
        range("lights.ceiling_radiance", li.ceiling_radiance, 0.0, 100.0)?;
        range("lights.window_radiance", li.window_radiance, 0.0, 100.0)?;
        triple("lights.window_tint", li.window_tint, 0.0, 10.0)?;
        let m = &self.materials;
        for (key, c) in [
            ("materials.table_colour", m.table_colour),
            ("materials.wall_colour", m.wall_colour),
        ] {
            for (ch, r) in ["r", "g", "b"].into_iter().zip(c) {
                range(&format!("{key} ({ch})"), r, 0.0, 1.0)?;
            }
        }
        range("materials.floor_grey", m.floor_grey, 0.0, 1.0)?;
        range("materials.colour_jitter", m.colour_jitter, 0.0, 10.0)?;
        scalar("materials.max_albedo", m.max_albedo, 0.0, 1.0)?;
        range(
            "materials.second_colour_dim",
            m.second_colour_dim,
            0.0,
            10.0,
        )?;
        triple("materials.wood_light", m.wood_light, 0.0, 1.0)?;
        range("materials.wood_light_scale", m.wood_light_scale, 0.0, 10.0)?;
        triple("materials.wood_dark", m.wood_dark, 0.0, 1.0)?;
        range("materials.wood_dark_scale", m.wood_dark_scale, 0.0, 10.0)?;
        range(
            "materials.wood_rings_per_m",
            m.wood_rings_per_m,
            0.0,
            1000.0,
        )?;
        range("materials.tile_grout_grey", m.tile_grout_grey, 0.0, 1.0)?;
        range("materials.tile_size_m", m.tile_size_m, 1e-3, 10.0)?;
        range(
            "materials.noise_features_per_m",
            m.noise_features_per_m,
            0.0,
            1000.0,
        )?;
        range("materials.stripes_per_m", m.stripes_per_m, 0.0, 1000.0)?;
        triple(
            "materials.glass_absorption_per_m",
            m.glass_absorption_per_m,
            0.0,
            1000.0,
        )?;
        triple(
            "materials.plastic_absorption_per_m",
            m.plastic_absorption_per_m,
            0.0,
            1000.0,
        )?;
        range("materials.absorption_scale", m.absorption_scale, 0.0, 100.0)?;
        if !(1..=64).contains(&self.render.max_bounces) {
            return bad("render.max_bounces", "must be within 1..=64".into());
        }
        if self.render.reflection_bounces > 4 {
            return bad("render.reflection_bounces", "must be within 0..=4".into());
        }
        let l = self.render.lights;
        if !(l[0] >= 1 && l[0] <= l[1] && l[1] <= 8) {
            return bad(
                "render.lights",
                "must be [min, max] with 1 ≤ min ≤ max ≤ 8".into(),
            );
        }
        scalar("render.glass_ior", self.render.glass_ior, 1.0, 3.0)?;
        scalar("render.plastic_ior", self.render.plastic_ior, 1.0, 3.0)?;
        range("render.exposure", self.render.exposure, 0.01, 100.0)?;
        if !(8..=1024).contains(&self.render.mesh_segments) {
            return bad("render.mesh_segments", "must be within 8..=1024".into());
        }
        let s = &self.sensor;
        scalar("sensor.baseline_m", s.baseline_m, 1e-3, 1.0)?;
        scalar("sensor.subpixel_rms", s.subpixel_rms, 0.0, 5.0)?;
        range(
            "sensor.min_range_m..max_range_m",
            [s.min_range_m, s.max_range_m],
            0.0,
            100.0,
        )?;
        range(
            "sensor.transparent_missing",
            s.transparent_missing,
            0.0,
            1.0,
        )?;
        scalar("sensor.fresnel_gain", s.fresnel_gain, 0.0, 100.0)?;
        scalar("sensor.distortion_gain", s.distortion_gain, 0.0, 100.0)?;
        range("sensor.surface_return", s.surface_return, 0.0, 1.0)?;
        range("sensor.back_wall_return", s.back_wall_return, 0.0, 1.0)?;
        range("sensor.layer_mix", s.layer_mix, 0.0, 1.0)?;
        scalar("sensor.surface_noise_m", s.surface_noise_m, 0.0, 0.1)?;
        if s.edge_band_px > 64 {
            return bad("sensor.edge_band_px", "must be ≤ 64".into());
        }
        scalar(
            "sensor.edge_missing_factor",
            s.edge_missing_factor,
            0.0,
            10.0,
        )?;
        scalar("sensor.blob_px", s.blob_px, 0.0, 64.0)?;
        range("sensor.opaque_missing", s.opaque_missing, 0.0, 1.0)?;
        scalar(
            "sensor.edge_dropout_probability",
            s.edge_dropout_probability,
            0.0,
            1.0,
        )?;
        scalar("sensor.grazing_cos_min", s.grazing_cos_min, 0.0, 1.0)?;
        let lb = &self.labels;
        scalar(
            "labels.support_band_fraction",
            lb.support_band_fraction,
            0.0,
            1.0,
        )?;
        scalar(
            "labels.contact_tolerance_m",
            lb.contact_tolerance_m,
            0.0,
            0.1,
        )?;
        scalar("labels.occlusion_jump_m", lb.occlusion_jump_m, 1e-4, 1.0)?;
        if lb.boundary_dilation_px > 16 {
            return bad("labels.boundary_dilation_px", "must be ≤ 16".into());
        }
        let u = self.output.raw_depth_units_per_m;
        if !(u.is_finite() && u > 0.0 && u * self.sensor.max_range_m <= 65535.0) {
            return bad(
                "output.raw_depth_units_per_m",
                format!(
                    "= {u} must be > 0 and keep sensor.max_range_m ({} m) below 65535 units",
                    self.sensor.max_range_m
                ),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_empty_file_is_the_defaults() {
        assert_eq!(
            SynthConfig::from_toml("", "x").unwrap(),
            SynthConfig::default()
        );
    }

    #[test]
    fn test_unknown_key_is_named() {
        let e = SynthConfig::from_toml("[camera]\nelevation = [1.0, 2.0]\n", "my.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("my.toml") && e.contains("elevation"), "{e}");
    }

    #[test]
    fn test_inverted_range_is_named() {
        let e = SynthConfig::from_toml("[camera]\nelevation_deg = [60.0, 20.0]\n", "c.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("camera.elevation_deg"), "{e}");
    }

    /// Issue #16: the room, lights and materials keys are validated like the others.
    #[test]
    fn test_bad_room_lights_and_materials_values_are_named() {
        for (text, key) in [
            ("[lights]\nintensity = [1.1, 0.5]\n", "lights.intensity"),
            (
                "[lights]\nwindow_tint = [1.0, -1.0, 1.0]\n",
                "lights.window_tint",
            ),
            ("[lights]\nheight_m = [0.5, 2.0]\n", "lights.height_m"),
            ("[room]\nmargin_y_m = [0.0, 1.0]\n", "room.margin_y_m"),
            (
                "[room]\nwindow_bottom_m = [1.0, 1.5]\n",
                "room.window_bottom_m",
            ),
            (
                "[materials]\ntile_size_m = [0.0, 0.1]\n",
                "materials.tile_size_m",
            ),
            (
                "[materials]\ntable_colour = [[0.2, 0.7], [0.2, 1.6], [0.1, 0.5]]\n",
                "materials.table_colour (g)",
            ),
            (
                "[camera]\nlook_at_height_fraction = 1.5\n",
                "camera.look_at_height_fraction",
            ),
            (
                "[materials]\nwood_colour = [0.5, 0.3, 0.2]\n",
                "wood_colour",
            ),
        ] {
            let e = SynthConfig::from_toml(text, "r.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains("r.toml") && e.contains(key), "{text}: {e}");
        }
        let e = SynthConfig::from_toml("[lights]\nheight_m = [0.5, 2.0]\n", "r.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("room.ceiling_height_m"), "{e}");
    }
}
