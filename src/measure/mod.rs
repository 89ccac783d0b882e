//! The paper's measurements (docs/MODEL.md, "Measurements"), reading the core's state. Nothing here
//! changes the simulation: a measured run and an unmeasured one are bit-identical.
//!
//! - [`instant`]: φ, Z (with and without rattlers), S2, θ_{e·ŷ}, the stress tensor, over the
//!   measurement window (particles more than `wall_exclusion` d̄ from either wall line);
//! - [`cycle`]: per-oscillation J', μ', μ'', |μ*|, η', η'', |η*| and shear-rate-weighted φ, Z, S2;
//! - [`schedule`]: when samples are taken (shared by `arrest run` and the viewer), and the
//!   buffer of the cycle in progress;
//! - [`stats`]: means with block-averaging standard errors;
//! - [`relaxation`]: exponential relaxation fits over accumulated strain.

pub mod asymmetry;
pub mod cycle;
pub mod frame;
pub mod instant;
pub mod relaxation;
pub mod schedule;
pub mod stats;

pub use instant::{MeasureSet, Sample, Stress, Window};
