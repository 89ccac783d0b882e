//! Headless commands at the edge of the program: the run (and, built on it, the demo, the
//! accuracy study). They compose the core, the measurements, the scene presets and the outputs.

pub mod accuracy;
#[cfg(feature = "render")]
pub mod demo;
pub mod outputs;
pub mod progress;
pub mod run;
pub mod summary;

pub use crate::driver::with_pool;
