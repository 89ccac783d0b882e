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
//! - [`system`]: the state and the Heun/Euler step.
//! - [`preparation`]: random and pre-sheared packings.
//! - [`parallel`]: deterministic chunked parallelism.

pub mod contact_law;
pub mod drag;
pub mod drive;
pub mod error;
pub mod geometry;
pub mod motion;
pub mod parallel;
pub mod params;
pub mod preparation;
pub mod rng;
pub mod stability;
pub mod system;
pub mod units;

pub use drive::{Drive, DriveState};
pub use error::CoreError;
pub use params::{Derived, Integrator, ModelParams};
pub use system::{
    ContactView, Dof, Guards, LiveChange, Particle, Pose, System, SystemState, WallRow, WallState,
    WallsSpec,
};
