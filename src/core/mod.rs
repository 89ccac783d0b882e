//! The simulation core: a 2D discrete-element model of frictional ellipses in a viscous fluid,
//! overdamped, between two rough walls at imposed pressure, periodic in x, under steady or
//! oscillatory shear (docs/MODEL.md).
//!
//! Pure: no GUI, GPU, file-format or measurement code is imported here. Everything outside the
//! core reads its state through [`System`]'s accessors and [`SystemState`].
//!
//! - [`units`]: η_f = P = d̄ = 1.
//! - [`params`]: model parameters and derived quantities (k_n, t0, δt).
//! - [`drag`]: Chwang–Wu coefficients and mobilities.
//! - [`geometry`]: ellipse shape, broad phase (cell list, Verlet pairs), narrow phase
//!   (Perram–Wertheim detection, common-normal overlap; discs exactly).
//! - [`drive`]: steady and oscillatory shear.
//! - [`contact_law`]: harmonic normal force, Coulomb-capped tangential spring, torques.
//! - [`motion`]: overdamped mobility and the integrator updates.
//! - [`state`]: the plain state types (poses, walls, [`SystemState`]).
//! - [`system`]: [`System`]: construction, reading, setters.
//! - `model`: the live state the step works on (crate-private).
//! - [`pipeline`]: the Heun/Euler step and the scratch buffers it owns.
//! - [`guards`]: step guards, pass reports, [`StepFailure`].
//! - [`evaluated`]: [`Evaluated`], the read-only view measurements take.
//! - [`orientation`]: S2 and θ of a set of directions (measure and the pre-shear use it).
//! - [`preparation`]: random and pre-sheared packings.
//! - [`parallel`]: deterministic chunked parallelism.
//! - [`lanes`]: four-lane f64 arithmetic for the batched contact kernel.
//! - `ab` (feature `ab`, benchmarks only): the variant an in-process A/B experiment runs.

#[cfg(feature = "ab")]
pub mod ab;
pub mod contact_law;
pub mod drag;
pub mod drive;
pub mod error;
pub mod evaluated;
pub mod geometry;
pub mod guards;
pub mod hash;
pub mod lanes;
mod model;
pub mod motion;
pub mod orientation;
pub mod parallel;
pub mod params;
pub mod pipeline;
pub mod preparation;
pub mod rng;
pub mod stability;
pub mod state;
pub mod system;
pub mod units;

pub use drive::{Drive, DriveState};
pub use error::CoreError;
pub use evaluated::Evaluated;
pub use guards::{Guards, PassReport, StepFailure, StepFailureKind};
pub use params::{Derived, Integrator, ModelParams};
pub use pipeline::StepCounters;
pub use state::{
    ContactView, Dof, LiveChange, Particle, Pose, SystemState, WallRow, WallState, WallsSpec,
};
pub use system::System;
