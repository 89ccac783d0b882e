//! The renderer, shared by the headless path and the viewer. It reads plain
//! [`FrameSnapshot`](crate::measure::frame::FrameSnapshot)s and knows nothing of the simulation.
//!
//! - [`colormap`]: the cyclic orientation map and the contact palette, in linear light;
//! - [`style`]: colour modes and drawing options (no GPU needed: `.rrd` outlines use them too);
//! - [`scene`]: instanced ellipses, walls, periodic images and the force network (wgpu);
//! - [`overlay`]: labels, numbers and legends (egui painter), and the frame layout;
//! - [`offscreen`]: a window-less device rendering frames to RGBA8 pixels.

pub mod colormap;
#[cfg(feature = "render")]
pub mod offscreen;
#[cfg(feature = "render")]
pub mod overlay;
#[cfg(feature = "render")]
pub mod scene;
pub mod style;

#[cfg(feature = "render")]
pub use offscreen::{Offscreen, RenderError};
#[cfg(feature = "render")]
pub use scene::SceneRenderer;
pub use style::{ColourMode, SceneStyle};
