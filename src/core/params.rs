//! Model and numerical parameters (docs/MODEL.md, "Units and parameters"), validated,
//! and the quantities derived from them (k_n, k_t, t0, δt, the mobilities).

use super::drag::ChwangWu;
use super::error::CoreError;
use super::units::{FLUID_VISCOSITY, MEAN_DIAMETER, PRESSURE};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Time integrator for the overdamped equations of motion.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// Heun's method (explicit trapezoid, second order): the paper's integrator.
    Heun,
    /// Explicit Euler (first order), for the accuracy study.
    Euler,
}

impl Integrator {
    /// The name used in presets.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Heun => "heun",
            Integrator::Euler => "euler",
        }
    }

    /// Force evaluations per step.
    pub fn stages(self) -> usize {
        match self {
            Integrator::Heun => 2,
            Integrator::Euler => 1,
        }
    }
}

/// How the fluid's drag and torque on a particle depend on its size (docs/MODEL-NOTES.md, "The J
/// scale"). The paper prints its 2D formulas without a length; its references (Chwang & Wu,
/// Datta & Srivastava) give the force and torque on a spheroid with one.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DragLaw {
    /// As printed: F = 3π η_f c Δu, with no length, and T = 4π η_f a b c Δω (the default until
    /// 2026-12-20; the steady-shear laws it gives are those of the paper at a J 3.5–4 times
    /// larger: docs/MODEL-NOTES.md, "The J scale").
    AsPrinted,
    /// Chwang–Wu's force and torque on a prolate spheroid, F = 6π η_f a c Δu and
    /// T = 8π η_f a b² c Δω, with lengths in units of the mean area-equivalent radius
    /// R̄ = d̄/2: the printed force times 2a/R̄ and the printed torque times 2b/R̄.
    ChwangWu,
    /// The same spheroid formulas with lengths in units of the mean minor semi-axis
    /// b̄ = R̄/√α (the unit of a code that fixes b and sets a = αb): the printed force times
    /// 2a/b̄ and the printed torque times 2b/b̄ (6 and 2 for the mean particle at α = 3; 2 and 2
    /// for discs, as [`DragLaw::ChwangWu`]). The default (docs/MODEL.md): the one reading that
    /// puts the steady-shear φ and Z where the paper's laws have them (docs/MODEL-NOTES.md,
    /// "The default drag law").
    #[default]
    ChwangWuMinorAxis,
}

impl DragLaw {
    /// The law of a saved state that names none: written before the choice existed, under the
    /// printed formulas (not [`Default`], so that changing the default keeps old files' law).
    pub fn unnamed() -> DragLaw {
        DragLaw::AsPrinted
    }

    /// The length unit (d̄) of the spheroid formulas for particles of semi-axes `a`, `b` (d̄;
    /// α = a/b is the same for every particle); none for the printed formulas, which have no
    /// length.
    fn unit(self, a: f64, b: f64) -> Option<f64> {
        match self {
            DragLaw::AsPrinted => None,
            DragLaw::ChwangWu => Some(MEAN_RADIUS),
            DragLaw::ChwangWuMinorAxis => Some(MEAN_RADIUS / (a / b).sqrt()),
        }
    }

    /// Factor on the printed translational drag of a particle with semi-axes `a`, `b` (d̄):
    /// 2a/unit, or 1 as printed.
    pub fn force_factor(self, a: f64, b: f64) -> f64 {
        self.unit(a, b).map_or(1.0, |unit| 2.0 * a / unit)
    }

    /// Factor on the printed rotational drag of a particle with semi-axes `a`, `b` (d̄):
    /// 2b/unit, or 1 as printed.
    pub fn torque_factor(self, a: f64, b: f64) -> f64 {
        self.unit(a, b).map_or(1.0, |unit| 2.0 * b / unit)
    }
}

/// Which way the fluid's rotation ω_f turns (docs/MODEL-NOTES.md, "The sign of the fluid's
/// rotation"). The paper prints u_f = (γ̇ y, 0) and ω_f = γ̇/2; the vorticity of that flow is −γ̇,
/// so a physical fluid turns at −γ̇/2 (counter-clockwise positive).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FluidRotation {
    /// ω_f = −γ̇/2, half the flow's vorticity (docs/MODEL.md): a free ellipse tumbles with the flow.
    #[default]
    Vorticity,
    /// ω_f = +γ̇/2 taken literally as printed: the fluid torque turns particles against the flow.
    AsPrinted,
}

impl FluidRotation {
    /// ω_f/γ̇.
    pub fn per_shear_rate(self) -> f64 {
        match self {
            FluidRotation::Vorticity => -0.5,
            FluidRotation::AsPrinted => 0.5,
        }
    }
}

/// The fluid's velocity normal to the walls (docs/MODEL-NOTES.md, "Reaching a steady state at
/// high J"). The model's fluid, u_f = (γ̇ (y − y_mid), 0), has none, so a column that dilates or
/// compacts drags every particle moving with it: at J ≳ 0.3 the approach to the steady state
/// takes thousands of units of strain. A fluid dilating with the cell, u_f,y = (ẏ_w/h) y (the
/// walls' y-velocities at the wall lines y = 0 and h), drags only the motion relative to that
/// affine dilation; it is a device for reaching the steady state, whose values are then measured
/// under the model's fluid, after a continuation long enough to be steady by itself (where
/// ẏ_w = 0 on average the two differ by the fluctuations of ẏ_w, which near jamming compact the
/// packing: measured at J = 0.0267). The top wall's own drag, ζ_w ẏ_w, stays relative to a fluid
/// at rest (relative to the fluid at its line it would vanish, and nothing would limit ẏ_w).
/// Units as in docs/MODEL.md: y in d̄, velocities in d̄ P/η_f.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FluidDilation {
    /// u_f,y = 0 (docs/MODEL.md).
    #[default]
    None,
    /// u_f,y = (ẏ_w/h) y.
    Affine,
}

impl FluidDilation {
    /// Whether this is the model's fluid (no y-velocity).
    pub fn is_none(&self) -> bool {
        *self == FluidDilation::None
    }
}

/// The mean area-equivalent radius R̄ = d̄/2, the length unit of [`DragLaw::ChwangWu`].
const MEAN_RADIUS: f64 = 0.5 * MEAN_DIAMETER;

/// Largest aspect ratio the model accepts (docs/MODEL.md: 1 ≤ α ≤ 10).
pub const MAX_ASPECT_RATIO: f64 = 10.0;

/// The parameters of the model that are fixed for a given system (the live ones, friction among
/// them, are changed through [`crate::core::System::set_live`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelParams {
    /// Aspect ratio α = a/b, 1 ≤ α ≤ 10 (α = 1: discs).
    pub aspect_ratio: f64,
    /// Normal contact stiffness in units of the pressure, k_n/P (paper: 3×10⁴).
    pub stiffness: f64,
    /// Tangential to normal stiffness, k_t/k_n (paper: 1/2).
    pub tangential_ratio: f64,
    /// Particle friction coefficient μp ≥ 0 (Coulomb cap |f_t| ≤ μp |f_n|).
    pub friction: f64,
    /// Time integrator.
    pub integrator: Integrator,
    /// Time step in units of the contact time t0 (paper: 0.1).
    pub dt_over_t0: f64,
    /// Verlet-list skin in units of d̄: pairs within a_i + a_j + skin are listed (default
    /// [`DEFAULT_SKIN`]).
    pub skin: f64,
    /// Multiplier on the top wall's drag ζ_w (1 is the model; preparations may use a more mobile
    /// wall while dilute).
    pub wall_drag_scale: f64,
    /// How drag and torque depend on particle size.
    #[serde(default = "DragLaw::unnamed")]
    pub drag_law: DragLaw,
    /// Which way the fluid's rotation turns.
    #[serde(default)]
    pub fluid_rotation: FluidRotation,
    /// The fluid's y-velocity: none (the model, u_f,y = 0) or dilating with the cell.
    #[serde(default, skip_serializing_if = "FluidDilation::is_none")]
    pub fluid_dilation: FluidDilation,
}

/// The default Verlet skin, 0.03 d̄ (0.1 until 2026-12-21). A numerical choice: the list holds
/// the pairs in contact plus those within the skin, and is rebuilt once some boundary point may
/// have moved half a skin. In the paper's scenes the fastest boundary point moves ~10⁻⁵ d̄ per
/// step (J = 0.1, δt = 0.1 t0), so a 0.03 d̄ skin still lasts 10³–10⁴ steps between rebuilds
/// (each costs about 5 steps), while the list has 18 % fewer pairs for discs and 9 % fewer for
/// ellipses than at 0.1: 3–4 % fewer instructions per step (docs/BENCHMARKS.md, "Issue 13,
/// fifteenth step"; the observables compared in docs/validation/skin_ab). Scenes that move
/// much faster per step (the viewer's) set a larger one.
pub const DEFAULT_SKIN: f64 = 0.03;

impl Default for ModelParams {
    fn default() -> Self {
        ModelParams {
            aspect_ratio: 3.0,
            stiffness: 3e4,
            tangential_ratio: 0.5,
            friction: 0.4,
            integrator: Integrator::Heun,
            dt_over_t0: 0.1,
            skin: DEFAULT_SKIN,
            wall_drag_scale: 1.0,
            drag_law: DragLaw::ChwangWuMinorAxis,
            fluid_rotation: FluidRotation::Vorticity,
            fluid_dilation: FluidDilation::None,
        }
    }
}

fn check(
    ok: bool,
    field: &'static str,
    value: f64,
    allowed: &'static str,
) -> Result<(), CoreError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(CoreError::Parameter { field, value, allowed })
    }
}

impl ModelParams {
    /// Whether the particles are discs (α = 1): isotropic drag, exact disc contacts, no
    /// direction to integrate.
    #[inline]
    pub fn discs(&self) -> bool {
        self.aspect_ratio == 1.0
    }

    /// Reject values outside the model's range, naming the field and the allowed range.
    pub fn validate(&self) -> Result<(), CoreError> {
        check(
            self.aspect_ratio >= 1.0 && self.aspect_ratio <= MAX_ASPECT_RATIO,
            "aspect_ratio",
            self.aspect_ratio,
            "1 ≤ α ≤ 10",
        )?;
        check(self.stiffness > 0.0, "stiffness", self.stiffness, "k_n/P > 0")?;
        check(
            self.tangential_ratio > 0.0,
            "tangential_ratio",
            self.tangential_ratio,
            "k_t/k_n > 0",
        )?;
        check(self.friction >= 0.0, "friction", self.friction, "μp ≥ 0")?;
        check(self.dt_over_t0 > 0.0, "dt", self.dt_over_t0, "δt/t0 > 0")?;
        check(self.skin > 0.0, "skin", self.skin, "skin > 0 (in d̄)")?;
        check(self.wall_drag_scale > 0.0, "wall_drag_scale", self.wall_drag_scale, "> 0")?;
        Ok(())
    }
}

/// Quantities derived from [`ModelParams`], used in the step loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Derived {
    /// Chwang–Wu coefficients at α.
    pub drag: ChwangWu,
    /// Normal stiffness k_n = (k_n/P)·P.
    pub normal_stiffness: f64,
    /// Tangential stiffness k_t.
    pub tangential_stiffness: f64,
    /// Contact time t0 = 3π η_f c_fa/(k_n √α).
    pub contact_time: f64,
    /// Time step δt.
    pub dt: f64,
    /// Mobility along the major axis, 1/(3π η_f c_fa).
    pub mobility_major: f64,
    /// Mobility along the minor axis, 1/(3π η_f c_fb).
    pub mobility_minor: f64,
    /// The fluid's rotation per unit shear rate, ω_f/γ̇.
    pub fluid_rotation: f64,
}

impl Derived {
    /// Derive from validated parameters.
    pub fn new(p: &ModelParams) -> Self {
        let drag = ChwangWu::new(p.aspect_ratio);
        let normal_stiffness = p.stiffness * PRESSURE;
        let contact_time = drag.contact_time(normal_stiffness);
        Derived {
            drag,
            normal_stiffness,
            tangential_stiffness: p.tangential_ratio * normal_stiffness,
            contact_time,
            dt: p.dt_over_t0 * contact_time,
            mobility_major: 1.0 / (3.0 * PI * FLUID_VISCOSITY * drag.c_fa),
            mobility_minor: 1.0 / (3.0 * PI * FLUID_VISCOSITY * drag.c_fb),
            fluid_rotation: p.fluid_rotation.per_shear_rate(),
        }
    }
}
