//! Units of the model (docs/MODEL.md, "Units and parameters").
//!
//! The fluid viscosity η_f and the imposed wall pressure P are both 1, so stresses are in units
//! of P, rates in units of P/η_f and times in units of η_f/P. Lengths are in units of the mean
//! area-equivalent diameter d̄ = 2√(ā b̄). In 2D, P is a force per length, so k_n/P is
//! dimensionless and overlaps scale as δ/d̄ ~ P/k_n.
//!
//! The constants are spelled out in the formulas (rather than silently dropped) so that every
//! expression in the core reads like the physics it implements.

/// Fluid viscosity η_f (the unit of viscosity).
pub const FLUID_VISCOSITY: f64 = 1.0;

/// Imposed pressure on the top wall, P (the unit of stress; a force per length in 2D).
pub const PRESSURE: f64 = 1.0;

/// Mean area-equivalent diameter d̄ = 2√(ā b̄) (the unit of length).
pub const MEAN_DIAMETER: f64 = 1.0;

/// Mean major semi-axis ā for aspect ratio α = a/b, from d̄ = 2√(ā b̄) with b̄ = ā/α:
/// ā = √α · d̄ / 2.
pub fn mean_major_semi_axis(aspect_ratio: f64) -> f64 {
    0.5 * aspect_ratio.sqrt() * MEAN_DIAMETER
}
