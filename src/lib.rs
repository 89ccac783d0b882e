//! arrest: DEM simulator for dense suspensions of elliptical particles under oscillatory shear.
pub mod cli;
pub mod core;
pub mod driver;
pub mod headless;
pub mod io;
pub mod measure;
pub mod render;
pub mod scene;
pub mod sweep;
#[cfg(feature = "gui")]
pub mod viewer;
