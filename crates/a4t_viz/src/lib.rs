//! Pictures a person reads at a glance: colour maps and palettes ([`colormap`]), an
//! embedded bitmap font ([`font`]), clipped drawing primitives ([`draw`]) and a composer
//! for captioned tile panels with colour bars ([`panel`]).
//!
//! Everything works on [`a4t_core::RgbImage`] in memory and is deterministic (same input,
//! same bytes); writing PNGs is the caller's job (`a4t_io::png`), so this crate stays on
//! layer 1 next to a4t_io and can be used by the generator and the depth crate alike.

pub mod colormap;
pub mod draw;
pub mod font;
pub mod panel;

pub use colormap::{
    AFFORDANCE_COLOURS, BOUNDARY_COLOURS, DepthColours, ErrorColours, affordance_colour,
    boundary_colour, error_ramp, inferno, instance_colour, turbo,
};
pub use draw::{
    blend, blit, draw_line, draw_rect_outline, fill_rect, overlay_labels, upscale_nearest,
};
pub use font::{draw_text, text_height, text_width};
pub use panel::{ColourBar, Panel, PanelLayout, Rect, TickUnit};
