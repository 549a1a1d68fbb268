//! Geometry for a4t: planes, deterministic RANSAC plane fitting, circle fitting.
//!
//! The multi-step reconstruction (DESIGN.md, "Multi-step reconstruction", step 3) fits a
//! plane to the rim points whose depth is known and intersects the camera rays of the
//! remaining boundary pixels with it; when objects stand on a table the plane's normal is
//! fixed to the table's and only its offset is estimated (DESIGN.md, "RANSAC plane fitting").
//!
//! Where to start reading:
//! - [`Plane`]: Hessian normal form `n·p + d = 0`, signed distance, ray and pixel-ray
//!   intersection, least-squares fit ([`Plane::fit_least_squares`]).
//! - [`fit_plane_ransac`] and [`fit_plane_with_normal_ransac`]: the two RANSAC variants,
//!   built from the generic [`ransac::run`] with an [`ransac::Estimator`], a
//!   [`ransac::Sampler`] and a [`ransac::RansacConfig`]; both return an owned
//!   [`ransac::RansacResult`].
//! - [`fit_circle_trimmed`]: a round opening's centre and radius from its rim points in
//!   the rim plane, robust to partial arcs and uneven sampling.
//!
//! Everything is `f64`, pure Rust, deterministic for a given seed.
//!
//! ```
//! use a4t_geom::{RansacConfig, fit_plane_ransac};
//! // A 10x10 grid on the plane z = 0.8 (facing the camera), plus two outliers.
//! let mut pts: Vec<[f64; 3]> = (0..100)
//!     .map(|i| [(i % 10) as f64 * 0.01, (i / 10) as f64 * 0.01, 0.8])
//!     .collect();
//! pts.extend([[0.0, 0.0, 0.5], [0.05, 0.05, 1.2]]);
//! let res = fit_plane_ransac(&pts, &RansacConfig::default())?;
//! let plane = res.model.expect("a plane");
//! assert!((plane.normal[2] + 1.0).abs() < 1e-9 && (plane.offset - 0.8).abs() < 1e-9);
//! assert_eq!(res.score, 100);
//! assert!(!res.inliers[100] && !res.inliers[101]);
//! # Ok::<(), a4t_geom::GeomError>(())
//! ```

// Index loops mirror the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

pub mod circle;
pub mod eigen;
pub mod error;
pub mod plane;
pub mod ransac;
pub mod rng;

pub use circle::{Circle, TrimmedCircle, fit_circle, fit_circle_algebraic, fit_circle_trimmed};
pub use error::GeomError;
pub use plane::Plane;
pub use ransac::{RansacConfig, RansacResult, fit_plane_ransac, fit_plane_with_normal_ransac};
