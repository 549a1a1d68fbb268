//! The gripper and the knobs of the proposals, loaded through serde (every key defaulted,
//! unknown keys refused).

use crate::ManipError;
use a4t_geom::RansacConfig;
use serde::{Deserialize, Serialize};

/// A parallel-jaw gripper. The default is a Robotiq 2F-85 (85 mm stroke), the gripper of
/// the paper's UR5 experiments class; any other two-finger gripper is a config.
///
/// Gripper frame (all proposals): z is the approach direction, the jaws close along x,
/// y completes the right-handed frame; the origin (TCP) is the centre between the pads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GripperConfig {
    /// A name for reports.
    pub name: String,
    /// Widest opening between the pads, metres (2F-85: 0.085).
    pub stroke_m: f64,
    /// How far behind the first surface the fingers meet the TCP may sit before the palm
    /// touches the object, metres (roughly the length of a 2F-85 finger; configurable).
    pub finger_length_m: f64,
    /// Stand-off of the pre-grasp (and pre-place) point along −z from the pose, metres:
    /// the last straight stretch of the approach (before it the arm's path is free).
    pub approach_distance_m: f64,
}

impl Default for GripperConfig {
    fn default() -> Self {
        Self {
            name: "robotiq_2f_85".into(),
            stroke_m: 0.085,
            finger_length_m: 0.04,
            approach_distance_m: 0.05,
        }
    }
}

/// The plane fitted to the rim points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RimPlaneFit {
    /// 3-point RANSAC with SVD refit: the paper's plane of the boundary, any tilt (then
    /// refused beyond `max_rim_tilt_deg` from the table).
    Free,
    /// With a table plane, the normal fixed to the table's and only the offset estimated
    /// (1-point RANSAC, median refit: DESIGN.md "RANSAC plane fitting", as the multi-step
    /// reconstruction's rim planes): a standing container's rim is parallel to the table,
    /// and points off the rim (a predicted contain region that misses the rim) cannot tilt
    /// it. Without a table plane the fit is free.
    TableParallel,
}

/// Where the pour pose's T lies in the rim plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PourPoint {
    /// The mean of the rim points, the paper's T [A4T, Sec. III-D]: the near rim covers
    /// more pixels than the far one and a cup in front hides part of it, so the mean
    /// leans towards the visible near rim, centimetres from the axis.
    RimMean,
    /// The rim's centre ([`crate::Pour::rim_centre_m`]: the fitted circle's centre for
    /// a round rim, else the middle of its extent), the point farthest inside the
    /// opening.
    RimCentre,
}

/// How proposals are computed from a frame ([`crate::propose()`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ProposalConfig {
    /// The gripper.
    pub gripper: GripperConfig,
    /// Fewest 3D points (valid depth) a wrap-grasp or support region needs for a grasp:
    /// the mean of 10 points with 2 mm of noise is good to 0.6 mm, and a small cup's
    /// support band at 0.7 m and 640x360 shows little more.
    pub min_region_points: usize,
    /// Fewest 3D rim points a contain region needs for a rim plane.
    pub min_rim_points: usize,
    /// Fraction of the rim points that must be RANSAC inliers of the rim plane. The rim
    /// is the most populated level among them; 30 % still accepts a contain mask that
    /// misses the rim on one side (predicted masks on true depth, ds200 test split: 44 %
    /// of pours succeed, 28 % with 0.5), while the inliers alone give T.
    pub min_rim_inlier_fraction: f64,
    /// Where T of the pour pose lies.
    pub pour_point: PourPoint,
    /// T of the pour pose lies this far above the rim plane, metres: the held
    /// container's lip must clear the rim (at the rim's height it would touch it, and a
    /// rim measured a centimetre too low puts the lip into the wall), while content
    /// released much higher scatters.
    pub pour_clearance_m: f64,
    /// Which rim plane is fitted when the table plane is known.
    pub rim_plane: RimPlaneFit,
    /// Rim-plane RANSAC (a4t_geom); 5 mm inlier band.
    pub rim_ransac: RansacConfig,
    /// With a table plane: the rim plane may tilt at most this far from it, degrees
    /// (the multi-step reconstruction uses the same bound for its rim planes).
    pub max_rim_tilt_deg: f64,
    /// A rim is taken to be round, and its centre and radius those of the circle fitted
    /// to its points in the rim plane ([`a4t_geom::fit_circle_trimmed`]), when the kept
    /// points lie within this fraction of the radius of it (RMS) and span at least a
    /// 60° arc (chord ≥ radius). A round rim measured through the true depth sits at
    /// 0.02–0.05 (its points span the wall's thickness); a rounded square, 0.06–0.10 for
    /// corner radii of 60 % to 0 % of the half side; other rims keep the middle of their
    /// extent.
    pub max_rim_circle_rms_ratio: f64,
    /// Rim points farther than this from the circle (or 3 robust σ, if larger) are
    /// trimmed before the circle is refitted, metres.
    pub rim_circle_trim_m: f64,
    /// The opening's width is twice this quantile of the rim points' distances from the
    /// rim centre: the radius for a round rim, the inscribed half width for a rectangle
    /// (the stacking check needs the narrowest way through).
    pub opening_quantile: f64,
    /// Half size of the window whose normals are averaged at a grasp's centre pixel.
    pub normal_window_px: usize,
    /// Half height of the slab (along the vertical) in which the object's width across
    /// the jaws is measured from its depth points, metres.
    pub width_slab_m: f64,
    /// The width uses this quantile and its complement of the points' positions along the
    /// jaw axis: robust to a few flying pixels at the silhouette while trimming well under
    /// a millimetre of a cup's width at 0.5 m (more trims measurably: 2 % cost 9 mm).
    pub width_quantile: f64,
    /// The jaws must open this much wider than the measured width, metres: a silhouette
    /// seen from a finite distance shows the chord 2R·√(1 − R²/d²), not the diameter, and
    /// the pixel grid loses up to half a pixel a side (together ≈ 4 mm for a 12 cm cup
    /// 0.35 m away), so the measurement runs short.
    pub jaw_clearance_m: f64,
    /// A pose or approach point lower than this above the table plane hits the table, metres.
    pub min_height_above_table_m: f64,
    /// With a table plane, points closer to it than this are the table's, metres: a
    /// predicted mask that spills onto the table must not pull a grasp onto it or widen
    /// the object (true support points there lift a support grasp by about a millimetre).
    pub table_band_m: f64,
    /// Stacking: the held cup is released with its base this far above the target's rim,
    /// metres.
    pub release_gap_m: f64,
}

impl Default for ProposalConfig {
    fn default() -> Self {
        Self {
            gripper: GripperConfig::default(),
            min_region_points: 10,
            min_rim_points: 12,
            min_rim_inlier_fraction: 0.3,
            pour_point: PourPoint::RimCentre,
            pour_clearance_m: 0.01,
            rim_plane: RimPlaneFit::TableParallel,
            rim_ransac: RansacConfig::default(),
            max_rim_tilt_deg: 30.0,
            max_rim_circle_rms_ratio: 0.06,
            rim_circle_trim_m: 0.002,
            opening_quantile: 0.1,
            normal_window_px: 2,
            width_slab_m: 0.01,
            width_quantile: 0.005,
            jaw_clearance_m: 0.005,
            min_height_above_table_m: 0.002,
            table_band_m: 0.003,
            release_gap_m: 0.005,
        }
    }
}

impl ProposalConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), ManipError> {
        let positive = [
            ("gripper.stroke_m", self.gripper.stroke_m),
            ("gripper.finger_length_m", self.gripper.finger_length_m),
            (
                "gripper.approach_distance_m",
                self.gripper.approach_distance_m,
            ),
            ("width_slab_m", self.width_slab_m),
            ("max_rim_tilt_deg", self.max_rim_tilt_deg),
            ("max_rim_circle_rms_ratio", self.max_rim_circle_rms_ratio),
            ("rim_circle_trim_m", self.rim_circle_trim_m),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(key, v, "must be finite and > 0"));
            }
        }
        for (key, v) in [
            ("min_height_above_table_m", self.min_height_above_table_m),
            ("table_band_m", self.table_band_m),
            ("jaw_clearance_m", self.jaw_clearance_m),
            ("release_gap_m", self.release_gap_m),
            ("pour_clearance_m", self.pour_clearance_m),
        ] {
            if !v.is_finite() {
                return Err(invalid(key, v, "must be finite"));
            }
        }
        if !(0.0..=1.0).contains(&self.min_rim_inlier_fraction) {
            return Err(invalid(
                "min_rim_inlier_fraction",
                self.min_rim_inlier_fraction,
                "must be in [0, 1]",
            ));
        }
        if !(0.0..=1.0).contains(&self.opening_quantile) {
            return Err(invalid(
                "opening_quantile",
                self.opening_quantile,
                "must be in [0, 1]",
            ));
        }
        if !(0.0..0.5).contains(&self.width_quantile) {
            return Err(invalid(
                "width_quantile",
                self.width_quantile,
                "must be in [0, 0.5)",
            ));
        }
        for (key, v) in [
            ("min_region_points", self.min_region_points),
            ("min_rim_points", self.min_rim_points),
        ] {
            if v < 3 {
                return Err(invalid(key, v as f64, "must be at least 3"));
            }
        }
        self.rim_ransac
            .validate()
            .map_err(|e| ManipError::InvalidConfig {
                key: "rim_ransac",
                value: e.to_string(),
                reason: "invalid RANSAC configuration",
            })
    }
}

fn invalid(key: &'static str, value: f64, reason: &'static str) -> ManipError {
    ManipError::InvalidConfig {
        key,
        value: value.to_string(),
        reason,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_defaults_are_valid_and_round_trip() {
        let c = ProposalConfig::default();
        c.validate().unwrap();
        let json = serde_json::to_string(&c).unwrap();
        let back: ProposalConfig = serde_json::from_str(&json).unwrap();
        assert_eq!(back, c);
        assert_eq!(c.gripper.stroke_m, 0.085);
    }

    #[test]
    fn test_other_gripper_from_partial_json_and_bad_key_named() {
        let c: ProposalConfig =
            serde_json::from_str(r#"{"gripper": {"name": "wide", "stroke_m": 0.14}}"#).unwrap();
        assert_eq!(c.gripper.stroke_m, 0.14);
        assert_eq!(c.gripper.finger_length_m, 0.04);
        assert!(serde_json::from_str::<ProposalConfig>(r#"{"strok_m": 1}"#).is_err());
        let bad = ProposalConfig {
            gripper: GripperConfig {
                stroke_m: -1.0,
                ..GripperConfig::default()
            },
            ..ProposalConfig::default()
        };
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("gripper.stroke_m"), "{e}");
    }
}
