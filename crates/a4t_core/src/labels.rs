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
