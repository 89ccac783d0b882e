//! arrest: DEM simulator for dense suspensions of elliptical particles under oscillatory shear.
pub mod core;
