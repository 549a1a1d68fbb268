//! Procedural TRANS-AFF-style scenes of transparent containers [A4T, Sec. IV-A]:
//! parametric solids with real wall and base thickness ([`shape`], [`mesh`]), a
//! Whitted-style ray tracer with refraction and Fresnel reflection ([`render`]), an
//! active-stereo sensor model calibrated to real D435 data ([`sensor`]), labels
//! ([`labels`]) and exact geometry, written in a4t's dataset format
//! (`a4t_io::dataset`, which is also the reader).
//!
//! Where to start reading: [`generate::generate_scene`] (one scene from
//! `(config, seed, index)`), then [`scene::Scene::random`] and [`render::render`].
//! The configuration with every default, commented, is `configs/synth.toml`.
//!
//! # Frames
//! The table frame is the world frame: origin at the centre of the table top, z up.
//! Each container's frame has its origin at the centre of the bottom of its outer base
//! and z along its axis (containers stand upright). The camera frame is OpenCV's.
//!
//! # Label rules (exact)
//! Every pixel casts one ray through its centre (pixel centres at integer coordinates).
//! Its *first hit* — the first surface of any kind the straight ray meets — defines all
//! ground truth, because the opaque twin has exactly the same geometry:
//! - **depth**: z (camera frame) of the first hit; **normal**: the solid's analytic
//!   normal there (interpolated from the mesh vertices), in the camera frame, flipped to
//!   face the camera (n·ray < 0);
//! - **instance** k: the first hit is on container k (the container *as seen*, including
//!   everything seen through it);
//! - **affordance** of a container pixel, from the part of the solid the first hit lies
//!   on and its height z in the container frame:
//!   - inner wall or inner floor (only visible through the opening) → **contain** (1);
//!   - rim (the flat top of the wall) → **wrap-grasp** (2);
//!   - outer wall or outer base with `z ≤ h_s` → **support** (3), where
//!     `h_s = base_thickness + labels.support_band_fraction · height` (default 0.1);
//!   - the rest of the outer wall → **wrap-grasp** (2).
//!
//!   Why a band: from an elevated camera the base of a container is never seen directly;
//!   it shows only through the lowest part of the outer wall, the part in front of the
//!   solid base (`z ≤ base_thickness`). The band adds `0.1·height` so that thin-based
//!   cups (1–2 mm) still get a support region a few pixels tall, and it keeps support
//!   depth-continuous with wrap-grasp and touching the contact edge, which is what the
//!   multi-step reconstruction relies on [A4T, Sec. III-B]. `h_s` is written per object.
//! - **boundaries** (ClearGrasp's ids): on the object side of each edge, a container
//!   pixel p with a 4-neighbour q of another instance is a *contact edge* (2) when q is
//!   the table top, p's 3D point is within `labels.contact_tolerance_m` (5 mm) of the
//!   table plane and |z_p − z_q| ≤ `labels.occlusion_jump_m` (1 cm); otherwise it is an
//!   *occlusion boundary* (1) unless q is nearer by more than the jump (then q's object
//!   owns the edge). Inside one container a neighbour farther by more than the jump (the
//!   rim over the cavity) also makes p an occlusion boundary. Both are then dilated by
//!   `labels.boundary_dilation_px` (contact only onto table pixels; occlusion wins).
//!   This follows ClearGrasp's "contact edge = mask edge that is not an occlusion
//!   boundary, depth edges near the table are not occlusions" [ClearGrasp, Sec. III-B]
//!   but decides from exact geometry instead of a Sobel filter.

pub mod config;
pub mod distractor;
pub mod error;
pub mod generate;
pub mod labels;
pub mod math;
pub mod mesh;
pub mod preview;
pub mod render;
pub mod scene;
pub mod sensor;
pub mod shape;
pub mod stats;

pub use config::SynthConfig;
pub use error::SynthError;
pub use generate::{GeneratedScene, generate_dataset, generate_scene, generate_shard};
