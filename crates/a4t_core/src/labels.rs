//! Label ids shared by every crate (DESIGN.md, "Conventions").

use serde::{Deserialize, Serialize};

/// Affordance label ids: 0 background, 1 contain, 2 wrap-grasp, 3 support.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum Affordance {
    /// Not part of a container.
    Background = 0,
    /// The inner surface seen through the opening.
    Contain = 1,
    /// The outer wall.
    WrapGrasp = 2,
    /// The base region.
    Support = 3,
}

impl Affordance {
    /// The three foreground classes, in id order.
    pub const FOREGROUND: [Affordance; 3] = [
        Affordance::Contain,
        Affordance::WrapGrasp,
        Affordance::Support,
    ];

    /// The label id.
    pub const fn id(self) -> u8 {
        self as u8
    }

    /// From a label id.
    pub const fn from_id(id: u8) -> Option<Self> {
        match id {
            0 => Some(Self::Background),
            1 => Some(Self::Contain),
            2 => Some(Self::WrapGrasp),
            3 => Some(Self::Support),
            _ => None,
        }
    }

    /// Lower-case name, as in tables.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Background => "background",
            Self::Contain => "contain",
            Self::WrapGrasp => "wrap-grasp",
            Self::Support => "support",
        }
    }
}

/// Boundary label ids, as ClearGrasp's outlines: 0 background, 1 occlusion, 2 contact edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum Boundary {
    /// No boundary.
    Background = 0,
    /// Depth-discontinuous object edge.
    Occlusion = 1,
    /// Where the object touches the surface it stands on.
    Contact = 2,
}

/// The boundary label of one pixel from its class probabilities P(background, occlusion,
/// contact): argmax_c (ln P_c + b_c) with b_background = 0 and `log_offsets` = (b_occlusion,
/// b_contact), computed as argmax_c P_c·e^(b_c); ties go to the lower id, as torch's argmax.
///
/// Offsets (0, 0) are the plain argmax. Nonzero offsets shift the decision between the
/// classes by a prior ratio, the Bayes-optimal correction when the training prior differs
/// from the one the labels should follow (Saerens, Latinne & Decaestecker, Neural
/// Computation 2002); a network trained with class weights w_c (ClearGrasp's 1 : 5 : 3)
/// has its posterior tilted by about ln w_c, which offsets of about −ln w_c undo.
pub fn boundary_label(probabilities: [f32; 3], log_offsets: [f32; 2]) -> u8 {
    BoundaryDecision::new(log_offsets).label(probabilities)
}

/// [`boundary_label`] with its offsets' factors e^b computed once, for whole images.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundaryDecision {
    gains: [f32; 2],
}

impl BoundaryDecision {
    /// The decision with log offsets (b_occlusion, b_contact).
    pub fn new(log_offsets: [f32; 2]) -> Self {
        Self {
            gains: log_offsets.map(f32::exp),
        }
    }

    /// The label of one pixel's probabilities (as [`boundary_label`]).
    pub fn label(&self, probabilities: [f32; 3]) -> u8 {
        let scores = [
            probabilities[0],
            probabilities[1] * self.gains[0],
            probabilities[2] * self.gains[1],
        ];
        let mut best = 0;
        for c in 1..3 {
            if scores[c] > scores[best] {
                best = c;
            }
        }
        best as u8
    }
}

/// The eight container kinds of the A4T paper's TRANS-AFF dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectKind {
    /// Tapered thin-walled cup.
    DisposableCup,
    /// Tall straight cylinder.
    HighballCup,
    /// Cup with a rounded-rectangle cross-section.
    RectangularCup,
    /// Jar with a rounded-square cross-section and thick base.
    SquareJar,
    /// Short wide tumbler with a thick base.
    TumbleCup,
    /// Shallow curved bowl.
    Bowl,
    /// Cylindrical jar with a thick base.
    RoundJar,
    /// Measuring cup.
    MeasurementCup,
}

impl ObjectKind {
    /// All kinds, in a fixed order (class id = index + 1; 0 is background).
    pub const ALL: [ObjectKind; 8] = [
        ObjectKind::DisposableCup,
        ObjectKind::HighballCup,
        ObjectKind::RectangularCup,
        ObjectKind::SquareJar,
        ObjectKind::TumbleCup,
        ObjectKind::Bowl,
        ObjectKind::RoundJar,
        ObjectKind::MeasurementCup,
    ];

    /// Class id for detectors: 1..=8.
    pub fn class_id(self) -> u8 {
        Self::ALL
            .iter()
            .position(|k| *k == self)
            .map(|i| i as u8 + 1)
            .unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_boundary_label_offsets_by_hand() {
        // Plain argmax, ties to the lower id.
        assert_eq!(boundary_label([0.5, 0.3, 0.2], [0.0, 0.0]), 0);
        assert_eq!(boundary_label([0.4, 0.4, 0.2], [0.0, 0.0]), 0);
        assert_eq!(boundary_label([0.2, 0.4, 0.4], [0.0, 0.0]), 1);
        // ln 2 on occlusion: 0.3·2 = 0.6 > 0.5.
        assert_eq!(boundary_label([0.5, 0.3, 0.2], [2f32.ln(), 0.0]), 1);
        // −ln 5 on contact: 0.6 / 5 = 0.12 < 0.3 background.
        assert_eq!(boundary_label([0.3, 0.1, 0.6], [0.0, -(5f32.ln())]), 0);
        // Both: 0.25·e^1 = 0.68 vs 0.35·e^0.5 = 0.58 vs 0.4.
        assert_eq!(boundary_label([0.4, 0.25, 0.35], [1.0, 0.5]), 1);
    }
}
