//! Helpers shared by the integration tests.
#![allow(dead_code)]

use arrest::core::params::{DragLaw, FluidDilation, FluidRotation};
use arrest::core::{Drive, Integrator, ModelParams, Particle, System};

/// Model parameters for analytic tests: aspect ratio α, stiffness k_n/P, friction μp, δt/t0.
/// The drag is the printed one (no size dependence), so analytic answers carry no size factors;
/// the tests of the default law name it.
pub fn params(aspect_ratio: f64, stiffness: f64, friction: f64, dt_over_t0: f64) -> ModelParams {
    ModelParams {
        aspect_ratio,
        stiffness,
        tangential_ratio: 0.5,
        friction,
        integrator: Integrator::Heun,
        dt_over_t0,
        skin: 0.25,
        wall_drag_scale: 1.0,
        drag_law: DragLaw::AsPrinted,
        fluid_rotation: FluidRotation::Vorticity,
        fluid_dilation: FluidDilation::None,
    }
}

/// An ellipse with semi-axes (a, a/α).
pub fn ellipse(x: f64, y: f64, theta: f64, a: f64, alpha: f64) -> Particle {
    Particle { x, y, theta, a, b: a / alpha }
}

/// A wall-less system in a periodic box of length `lx`.
pub fn free_system(p: ModelParams, lx: f64, particles: &[Particle], drive: Drive) -> System {
    System::new(p, lx, particles, None, drive).expect("valid set-up")
}

use arrest::core::preparation::{self, PackingSpec, ScheduleOptions};

/// A random packing of `n` particles prepared and settled at stiffness k_n/P (small and soft, so
/// that it takes seconds).
pub fn prepared_packing(n: usize, alpha: f64, friction: f64, stiffness: f64, seed: u64) -> System {
    let target = params(alpha, stiffness, friction, 0.1);
    let spec = PackingSpec { count: n, aspect_ratio: alpha, polydispersity: 0.5, seed };
    let opts = ScheduleOptions::default();
    let (system, _) =
        preparation::prepare_random(&target, &spec, &opts, &mut |_| true).expect("preparation");
    system
}
