//! Narrow phase: the exact normal overlap δn, normal n and contact point c of two ellipses (and
//! of two discs, on their own fast path).
//!
//! Conventions (docs/MODEL.md, "Geometry"): r = r_j − r_i is the centre-to-centre vector through
//! the periodic image; the contact normal n is a unit vector from j to i (the normal force on i
//! is +k_n δn n); the contact point is returned relative to the centre of i (its lever arm).
//!
//! Method, for ellipses:
//! 1. A cheap separating-axis rejection on the centre line.
//! 2. Perram–Wertheim detection: maximise F(λ) = λ(1−λ) rᵀ[(1−λ)M_i + λM_j]⁻¹ r over λ ∈ \[0, 1\]
//!    by safeguarded Newton on ln F (concave), warm-started from the pair's last λ. Any λ with
//!    F(λ) ≥ 1 proves separation, so most non-touching pairs stop after one evaluation; the pair
//!    overlaps iff max F < 1. The maximiser gives the first normal ∝ [(1−λ)M_i + λM_j]⁻¹ r.
//! 3. Exact refinement to the common normal: minimise over unit u (from i toward j)
//!    f(u) = h_i(u) + h_j(u) − u·r, with h the support function. At the minimiser the support
//!    points p_i = r_i + M_i u/h_i and p_j = r_j − M_j u/h_j have antiparallel normals ±u and
//!    p_i − p_j ∥ u: docs/MODEL.md's common-normal pair. Its depth δn = f(u) = (p_i − p_j)·u is
//!    the minimum translation distance, positive iff the ellipses overlap. This is a 1D Newton
//!    iteration on the normal's angle — the same solution as Newton on the two boundary
//!    parameters, with one unknown instead of two (see docs/MODEL-NOTES.md). Pairs already in
//!    contact are warm-started from their last normal and skip step 2: the converged f is the
//!    signed overlap, and it turns negative continuously when the contact opens.
//!
//! The pair pass takes two shortcuts with the same results: pairs in contact go four at a time
//! through the first common-normal iteration ([`warm_normals_x4`]), and a pair out of contact
//! is first tested at its last λ ([`apart_at`], Perram–Wertheim's first evaluation), which
//! decides nearly every such pair without steps 1 and 2.
//!
//! The contact point is the midpoint (p_i + p_j)/2 of the two support points.

use super::ellipse::Ellipse;
use crate::core::lanes::{ALL_LANES, F4, F8, LANES, Lane};
use std::ops::{Div, Mul, Sub};

/// Perram–Wertheim Newton stops when the step in λ is below this.
pub const PW_LAMBDA_TOLERANCE: f64 = 1e-10;
/// At most this many Perram–Wertheim Newton iterations.
pub const PW_MAX_ITERATIONS: u32 = 60;
/// The common-normal Newton iteration ends when the angle step (radians) is below this; that
/// last step is applied to second order (residual angle error ~ κ·step², κ the relative
/// curvature variation: below 10⁻⁸ rad even at the sharpest tips, α = 10), so a pair whose normal
/// moved less than this since the last step costs a single evaluation.
pub const NORMAL_ANGLE_TOLERANCE: f64 = 1e-5;
/// At most this many common-normal Newton iterations.
pub const NORMAL_MAX_ITERATIONS: u32 = 60;
/// Largest single rotation of the normal in the common-normal iteration (radians), so that a poor
/// first guess cannot jump to another branch.
pub const NORMAL_MAX_STEP: f64 = 0.25;

/// What a pair remembers between evaluations to warm-start the solver, packed in 16 bytes:
/// in contact, the last normal u = (u_x, u_y) from i toward j; not in contact, the last
/// Perram–Wertheim λ (or NaN) and a NaN marker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairWarmStart {
    a: f64,
    b: f64,
}

impl PairWarmStart {
    /// A pair with no history.
    pub const COLD: PairWarmStart = PairWarmStart { a: f64::NAN, b: f64::NAN };

    /// In contact with unit normal u (from i toward j).
    #[inline]
    pub fn contact(ux: f64, uy: f64) -> Self {
        PairWarmStart { a: ux, b: uy }
    }

    /// Not in contact, with the last Perram–Wertheim λ (NaN if none).
    #[inline]
    pub fn apart(lambda: f64) -> Self {
        PairWarmStart { a: lambda, b: f64::NAN }
    }

    /// Whether the pair was in contact at the last evaluation.
    #[inline]
    pub fn in_contact(&self) -> bool {
        !self.b.is_nan()
    }

    /// The last normal (meaningful when in contact).
    #[inline]
    pub fn normal(&self) -> (f64, f64) {
        (self.a, self.b)
    }

    /// The last λ (NaN when in contact or never computed).
    #[inline]
    pub fn lambda(&self) -> f64 {
        if self.in_contact() { f64::NAN } else { self.a }
    }

    /// The same pair, now apart (keeps λ if it had one).
    #[inline]
    pub fn opened(&self) -> Self {
        PairWarmStart::apart(self.lambda())
    }

    /// The two stored words (for state files).
    pub fn to_words(&self) -> [f64; 2] {
        [self.a, self.b]
    }

    /// From the two stored words.
    pub fn from_words(w: [f64; 2]) -> Self {
        PairWarmStart { a: w[0], b: w[1] }
    }
}

impl Default for PairWarmStart {
    fn default() -> Self {
        Self::COLD
    }
}

/// The geometry of one contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactGeometry {
    /// Normal overlap δn > 0 (length).
    pub overlap: f64,
    /// x of the unit contact normal n, pointing from j to i.
    pub nx: f64,
    /// y of the same.
    pub ny: f64,
    /// x of the contact point relative to the centre of i, c − r_i.
    pub cx: f64,
    /// y of the same.
    pub cy: f64,
}

/// Outcome of the Perram–Wertheim stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PerramWertheim {
    /// The last λ evaluated (the maximiser, when the pair overlaps).
    pub lambda: f64,
    /// F at that λ.
    pub value: f64,
    /// Whether the ellipses overlap (max F < 1).
    pub overlap: bool,
    /// Newton iterations used.
    pub iterations: u32,
}

/// What the Perram–Wertheim function needs of one body: its shape matrix and √det M = a b.
#[derive(Clone, Copy, Debug, Default)]
struct PwBody<T> {
    m11: T,
    m12: T,
    m22: T,
    ab: T,
}

impl PwBody<f64> {
    /// Of one ellipse.
    #[inline(always)]
    fn of(e: &Ellipse) -> Self {
        PwBody { m11: e.m11, m12: e.m12, m22: e.m22, ab: e.a * e.b }
    }
}

/// F(λ) = λ(1−λ) q(λ)/D(λ) with q(λ) = rᵀ adj(C) r = (1−λ) q_i + λ q_j linear and D(λ) = det C
/// = (1−λ)² det M_i + λ² det M_j + λ(1−λ) x quadratic in λ, C = (1−λ)M_i + λM_j. Written once
/// for [`perram_wertheim`] and [`apart_at`], so that the two compute the same bits.
#[derive(Clone, Copy, Debug)]
struct PwCoefficients<T> {
    qi: T,
    qj: T,
    di: T,
    dj: T,
    x: T,
}

impl<T: Lane> PwCoefficients<T>
where
    f64: Mul<T, Output = T> + Sub<T, Output = T> + Div<T, Output = T>,
{
    /// The coefficients for bodies i, j with r = r_j − r_i (q_i = rᵀ adj(M_i) r, as
    /// [`Ellipse::adj_quad`]; det M = (ab)², as [`Ellipse::det`]).
    #[inline(always)]
    fn of(i: &PwBody<T>, j: &PwBody<T>, rx: T, ry: T) -> Self {
        let adj_quad = |m: &PwBody<T>| m.m22 * rx * rx - 2.0 * m.m12 * rx * ry + m.m11 * ry * ry;
        PwCoefficients {
            qi: adj_quad(i),
            qj: adj_quad(j),
            di: i.ab * i.ab,
            dj: j.ab * j.ab,
            x: i.m11 * j.m22 + i.m22 * j.m11 - 2.0 * i.m12 * j.m12,
        }
    }

    /// (1 − λ, q(λ), D(λ), F(λ)).
    #[inline(always)]
    fn value(&self, lambda: T) -> (T, T, T, T) {
        let (l1, q, d) = self.terms(lambda);
        (l1, q, d, lambda * l1 * q / d)
    }

    /// (1 − λ, q(λ), D(λ)).
    #[inline(always)]
    fn terms(&self, lambda: T) -> (T, T, T) {
        let l1 = 1.0 - lambda;
        let q = l1 * self.qi + lambda * self.qj;
        let d = l1 * l1 * self.di + lambda * lambda * self.dj + lambda * l1 * self.x;
        (l1, q, d)
    }

    /// F(λ)'s numerator λ(1−λ)q(λ) and denominator D(λ), as [`PwCoefficients::value`] computes
    /// them.
    #[inline(always)]
    fn numerator_and_determinant(&self, lambda: T) -> (T, T) {
        let (l1, q, d) = self.terms(lambda);
        (lambda * l1 * q, d)
    }
}

/// Whether F(λ) ≥ 1 for ellipses i, j with r = r_j − r_i at λ ∈ (0, 1): the first evaluation of
/// [`perram_wertheim`] started at λ, in the same arithmetic, which proves the pair apart. For a
/// pair whose warm start is `PairWarmStart::apart(λ)`, [`contact_ellipses`] then returns
/// `(PairWarmStart::apart(λ), None)` whichever way it gets there (its centre-line test, or
/// Perram–Wertheim stopping at that first evaluation), so a caller may write that result
/// without calling it: the same bits for one evaluation of F instead of the centre-line test
/// and the solver's set-up. Listed pairs out of contact mostly stay so between evaluations.
///
/// The test is made without the division: for a finite D > 0 and a numerator N = λ(1−λ)q
/// (finite, infinite or NaN), the rounded quotient fl(N/D) ≥ 1 exactly when N ≥ D (if N ≥ D the
/// exact quotient is ≥ 1 and rounding keeps it so; if N < D, N is at most D's predecessor, the
/// exact quotient is at most 1 − 2⁻⁵³, which is a double, and rounding stays below 1), so the
/// verdict is [`perram_wertheim`]'s bit for bit, without waiting for a divider on the way to the
/// branch. D = det C is positive for the positive definite shape matrices of ellipses, and
/// finite: it depends on the shape matrices only, not on r, and their entries are bounded by a²
/// (NaN if an angle is not finite: then, as where D ≤ 0, which no pair reaches, the answer is
/// no and the caller solves).
#[inline(always)]
pub fn apart_at(ei: &Ellipse, ej: &Ellipse, rx: f64, ry: f64, lambda: f64) -> bool {
    let c = PwCoefficients::of(&PwBody::of(ei), &PwBody::of(ej), rx, ry);
    let (numerator, d) = c.numerator_and_determinant(lambda);
    // No test of D < ∞ (which cannot fail, see above): it cost 2 % more instructions per step,
    // by code layout.
    d > 0.0 && numerator >= d
}

/// Maximise the Perram–Wertheim function for ellipses i, j with r = r_j − r_i, starting from λ0
/// (clamped into (0, 1)). Stops as soon as some F(λ) ≥ 1 proves separation.
pub fn perram_wertheim(
    ei: &Ellipse,
    ej: &Ellipse,
    rx: f64,
    ry: f64,
    lambda0: f64,
) -> PerramWertheim {
    let c = PwCoefficients::of(&PwBody::of(ei), &PwBody::of(ej), rx, ry);
    let PwCoefficients { qi, qj, di, dj, x } = c;
    let dq = qj - qi;
    let dd2 = 2.0 * (di + dj - x); // D''
    let mut lo = 0.0_f64;
    let mut hi = 1.0_f64;
    let mut lambda = if lambda0 > 0.0 && lambda0 < 1.0 { lambda0 } else { 0.5 };
    let mut value = 0.0;
    let mut iterations = 0;
    while iterations < PW_MAX_ITERATIONS {
        iterations += 1;
        let (l1, q, d, f) = c.value(lambda);
        value = f;
        if value >= 1.0 {
            return PerramWertheim { lambda, value, overlap: false, iterations };
        }
        if q <= 0.0 {
            // r = 0: coincident centres, F ≡ 0.
            return PerramWertheim { lambda, value: 0.0, overlap: true, iterations };
        }
        // Newton on G = ln F, which is concave on (0, 1).
        let d1 = -2.0 * l1 * di + 2.0 * lambda * dj + (1.0 - 2.0 * lambda) * x;
        let dq_q = dq / q;
        let d1_d = d1 / d;
        let g1 = 1.0 / lambda - 1.0 / l1 + dq_q - d1_d;
        let g2 = -1.0 / (lambda * lambda) - 1.0 / (l1 * l1) - dq_q * dq_q - dd2 / d + d1_d * d1_d;
        if g1 > 0.0 {
            lo = lambda;
        } else {
            hi = lambda;
        }
        let mut next = lambda - g1 / g2;
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        let step = next - lambda;
        lambda = next;
        if step.abs() < PW_LAMBDA_TOLERANCE {
            break;
        }
    }
    PerramWertheim { lambda, value, overlap: value < 1.0, iterations }
}

/// Result of the common-normal refinement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommonNormal {
    /// Signed depth f(u) = h_i + h_j − u·r: the overlap δn if positive, minus the gap along u if
    /// negative.
    pub depth: f64,
    /// Unit normal u from i toward j.
    pub ux: f64,
    /// y of the same.
    pub uy: f64,
    /// Contact point (p_i + p_j)/2 relative to the centre of i.
    pub cx: f64,
    /// y of the same.
    pub cy: f64,
    /// Newton iterations used.
    pub iterations: u32,
    /// Whether the angle step fell below [`NORMAL_ANGLE_TOLERANCE`].
    pub converged: bool,
}

/// The entries of a shape matrix M and its trace, as f64 or as lanes of several bodies.
#[derive(Clone, Copy, Debug, Default)]
pub struct ShapeMatrix<T> {
    /// M₁₁.
    pub m11: T,
    /// M₁₂.
    pub m12: T,
    /// M₂₂.
    pub m22: T,
    /// tr M = a² + b².
    pub trace: T,
}

impl ShapeMatrix<f64> {
    /// Of one body.
    #[inline(always)]
    pub fn of(e: &Ellipse) -> Self {
        ShapeMatrix { m11: e.m11, m12: e.m12, m22: e.m22, trace: e.trace }
    }
}

impl<T: Lane> ShapeMatrix<T> {
    /// M v (as [`Ellipse::mul`]).
    #[inline(always)]
    fn mul(&self, vx: T, vy: T) -> (T, T) {
        (self.m11 * vx + self.m12 * vy, self.m12 * vx + self.m22 * vy)
    }
}

/// One evaluation of the common-normal objective f(u) = h_i(u) + h_j(u) − u·r at a unit u: f
/// (`depth`), its first two derivatives in the normal's angle, the contact point, and what the
/// converged finish reuses.
#[derive(Clone, Copy, Debug)]
struct NormalEvaluation<T> {
    depth: T,
    d1: T,
    d2: T,
    cx: T,
    cy: T,
    mix: T,
    miy: T,
    mjx: T,
    mjy: T,
    pi: T,
    pj: T,
    inv_hi: T,
    inv_hj: T,
    inv_qi: T,
    inv_qj: T,
}

/// Evaluate f, f′, f″ and the contact point at u (scalar or lanes: the same operations).
#[inline(always)]
fn evaluate_normal<T: Lane>(
    mi: &ShapeMatrix<T>,
    mj: &ShapeMatrix<T>,
    rx: T,
    ry: T,
    ux: T,
    uy: T,
) -> NormalEvaluation<T>
where
    f64: Mul<T, Output = T> + Sub<T, Output = T> + Div<T, Output = T>,
{
    // Q = uᵀMu, P = u⊥ᵀMu, R = u⊥ᵀMu⊥ = tr M − Q, with u⊥ = (−u_y, u_x).
    let (mix, miy) = mi.mul(ux, uy);
    let (mjx, mjy) = mj.mul(ux, uy);
    let qi = ux * mix + uy * miy;
    let qj = ux * mjx + uy * mjy;
    let pi = -uy * mix + ux * miy;
    let pj = -uy * mjx + ux * mjy;
    let hi = qi.sqrt();
    let hj = qj.sqrt();
    // Reciprocals once: everything below multiplies.
    let inv_hi = 1.0 / hi;
    let inv_hj = 1.0 / hj;
    let inv_qi = inv_hi * inv_hi;
    let inv_qj = inv_hj * inv_hj;
    let ur = ux * rx + uy * ry;
    let upr = -uy * rx + ux * ry;
    // f' and f'' with respect to the normal's angle.
    let gi = pi * inv_hi;
    let gj = pj * inv_hj;
    let d1 = gi + gj - upr;
    let d2 = (mi.trace - 2.0 * qi - pi * gi * inv_hi) * inv_hi
        + (mj.trace - 2.0 * qj - pj * gj * inv_hj) * inv_hj
        + ur;
    let depth = hi + hj - ur;
    // Contact point (p_i + p_j)/2 relative to r_i: p_i − r_i = M_i u/h_i, p_j − r_i = r − M_j u/h_j.
    let cx = 0.5 * (mix * inv_hi + rx - mjx * inv_hj);
    let cy = 0.5 * (miy * inv_hi + ry - mjy * inv_hj);
    NormalEvaluation {
        depth,
        d1,
        d2,
        cx,
        cy,
        mix,
        miy,
        mjx,
        mjy,
        pi,
        pj,
        inv_hi,
        inv_hj,
        inv_qi,
        inv_qj,
    }
}

/// The converged finish: apply the last Newton step (|step| < [`NORMAL_ANGLE_TOLERANCE`]) to
/// second order in the angle instead of evaluating again. f(φ+s) = f + f's + f''s²/2, and the
/// support points move with d(Mu/h)/dφ = M u⊥/h − M u P/h³. Returns (depth, u_x, u_y, c_x, c_y).
#[inline(always)]
fn converged_normal<T: Lane>(
    e: &NormalEvaluation<T>,
    mi: &ShapeMatrix<T>,
    mj: &ShapeMatrix<T>,
    ux: T,
    uy: T,
    step: T,
) -> (T, T, T, T, T)
where
    f64: Mul<T, Output = T> + Sub<T, Output = T> + Div<T, Output = T>,
{
    let depth = e.depth + 0.5 * e.d1 * step;
    let (mpix, mpiy) = mi.mul(-uy, ux);
    let (mpjx, mpjy) = mj.mul(-uy, ux);
    let si = e.pi * e.inv_qi * e.inv_hi;
    let sj = e.pj * e.inv_qj * e.inv_hj;
    let dcx = 0.5 * ((mpix * e.inv_hi - e.mix * si) - (mpjx * e.inv_hj - e.mjx * sj));
    let dcy = 0.5 * ((mpiy * e.inv_hi - e.miy * si) - (mpjy * e.inv_hj - e.mjy * sj));
    let (s, c) = small_angle_sin_cos(step);
    let (ux, uy) = rotate_renormalised(ux, uy, s, c);
    (depth, ux, uy, e.cx + step * dcx, e.cy + step * dcy)
}

/// Minimise f(u) = h_i(u) + h_j(u) − u·r over unit vectors u, starting from (ux, uy).
#[inline(always)]
pub fn common_normal(
    ei: &Ellipse,
    ej: &Ellipse,
    rx: f64,
    ry: f64,
    ux0: f64,
    uy0: f64,
) -> CommonNormal {
    let (mut ux, mut uy) = (ux0, uy0);
    let (mi, mj) = (ShapeMatrix::of(ei), ShapeMatrix::of(ej));
    let mut iterations = 0;
    loop {
        iterations += 1;
        let e = evaluate_normal(&mi, &mj, rx, ry, ux, uy);
        let (d1, d2) = (e.d1, e.d2);
        let newton = d2 > 0.0 && d1.abs() < NORMAL_MAX_STEP * d2;
        let step = if newton { -d1 / d2 } else { -d1.signum() * NORMAL_MAX_STEP };
        if newton && step.abs() < NORMAL_ANGLE_TOLERANCE {
            let (depth, ux, uy, cx, cy) = converged_normal(&e, &mi, &mj, ux, uy, step);
            return CommonNormal { depth, ux, uy, cx, cy, iterations, converged: true };
        }
        if iterations >= NORMAL_MAX_ITERATIONS || !step.is_finite() {
            let (depth, cx, cy) = (e.depth, e.cx, e.cy);
            return CommonNormal { depth, ux, uy, cx, cy, iterations, converged: false };
        }
        (ux, uy) = rotate_unit(ux, uy, step);
    }
}

/// sin and cos of a small angle (|angle| < 10⁻³) by Taylor series, to the order where the
/// remainder is below rounding (|angle|⁶/720 < 2e-21).
#[inline(always)]
fn small_angle_sin_cos<T: Lane>(angle: T) -> (T, T)
where
    f64: Mul<T, Output = T> + Sub<T, Output = T> + Div<T, Output = T>,
{
    const SIXTH: f64 = 1.0 / 6.0;
    const TWENTIETH: f64 = 1.0 / 20.0;
    const TWELFTH: f64 = 1.0 / 12.0;
    let a2 = angle * angle;
    (angle * (1.0 - a2 * SIXTH * (1.0 - a2 * TWENTIETH)), 1.0 - 0.5 * a2 * (1.0 - a2 * TWELFTH))
}

/// (ux, uy) rotated by the angle whose sine and cosine are s and c, with one Newton step towards
/// |u| = 1 (exact to rounding for |u|² − 1 ~ 1e-16) to stop drift over many steps.
#[inline(always)]
fn rotate_renormalised<T: Lane>(ux: T, uy: T, s: T, c: T) -> (T, T)
where
    f64: Mul<T, Output = T> + Sub<T, Output = T> + Div<T, Output = T>,
{
    let rx = c * ux - s * uy;
    let ry = s * ux + c * uy;
    let k = 1.5 - 0.5 * (rx * rx + ry * ry);
    (rx * k, ry * k)
}

/// Rotate the unit vector (ux, uy) by `angle`, renormalising to stop drift over many steps.
#[inline]
pub fn rotate_unit(ux: f64, uy: f64, angle: f64) -> (f64, f64) {
    let (s, c) = if angle.abs() < 1e-3 { small_angle_sin_cos(angle) } else { angle.sin_cos() };
    rotate_renormalised(ux, uy, s, c)
}

/// [`rotate_unit`] in [`LANES`] lanes: each lane gets the scalar function's result bit for bit.
#[inline(always)]
pub fn rotate_unit_x4(ux: F4, uy: F4, angle: F4) -> (F4, F4) {
    let small = angle.abs().lt_mask(F4::splat(1e-3));
    let (s, c) = if small == ALL_LANES {
        small_angle_sin_cos(angle)
    } else {
        let (mut s, mut c) = ([0.0; LANES], [0.0; LANES]);
        for l in 0..LANES {
            let a = angle.0[l];
            let small = small >> l & 1 == 1;
            (s[l], c[l]) = if small { small_angle_sin_cos(a) } else { a.sin_cos() };
        }
        (F4(s), F4(c))
    };
    rotate_renormalised(ux, uy, s, c)
}

/// The inputs of [`warm_normals_x4`]: [`LANES`] pairs already in contact, as lanes.
#[derive(Clone, Copy, Debug, Default)]
pub struct WarmLanesIn {
    mi: ShapeMatrix<F4>,
    mj: ShapeMatrix<F4>,
    rx: F4,
    ry: F4,
    ux: F4,
    uy: F4,
}

impl WarmLanesIn {
    /// Lane `l`: bodies i and j, r = r_j − r_i, and the pair's warm start (in contact).
    #[inline(always)]
    pub fn set(&mut self, l: usize, ei: &Ellipse, ej: &Ellipse, rx: f64, ry: f64, u: (f64, f64)) {
        for (m, e) in [(&mut self.mi, ei), (&mut self.mj, ej)] {
            (m.m11.0[l], m.m12.0[l], m.m22.0[l], m.trace.0[l]) = (e.m11, e.m12, e.m22, e.trace);
        }
        (self.rx.0[l], self.ry.0[l]) = (rx, ry);
        (self.ux.0[l], self.uy.0[l]) = u;
    }

    /// Lanes `from..` set to lane 0 (the spare lanes of a short group).
    #[inline(always)]
    pub fn fill_from_first(&mut self, from: usize) {
        let lanes = [
            &mut self.mi.m11,
            &mut self.mi.m12,
            &mut self.mi.m22,
            &mut self.mi.trace,
            &mut self.mj.m11,
            &mut self.mj.m12,
            &mut self.mj.m22,
            &mut self.mj.trace,
            &mut self.rx,
            &mut self.ry,
            &mut self.ux,
            &mut self.uy,
        ];
        for v in lanes {
            for l in from..LANES {
                v.0[l] = v.0[0];
            }
        }
    }

    /// Lane `l`'s r = r_j − r_i.
    #[inline(always)]
    pub fn centre_offset(&self, l: usize) -> (f64, f64) {
        (self.rx.0[l], self.ry.0[l])
    }
}

/// The results of [`warm_normals_x4`], as lanes.
#[derive(Clone, Copy, Debug, Default)]
pub struct WarmLanesOut {
    depth: F4,
    ux: F4,
    uy: F4,
    cx: F4,
    cy: F4,
    /// Bit l: lane l converged.
    converged: u8,
}

impl WarmLanesOut {
    /// Lane `l` as [`contact_ellipses`] would return it, or `None` if its first common-normal
    /// iteration did not converge (the caller then runs [`contact_ellipses`]).
    #[inline(always)]
    pub fn lane(&self, l: usize) -> Option<(PairWarmStart, Option<ContactGeometry>)> {
        if self.converged >> l & 1 == 0 {
            return None;
        }
        let (ux, uy) = (self.ux.0[l], self.uy.0[l]);
        Some(if self.depth.0[l] > 0.0 {
            let geometry = ContactGeometry {
                overlap: self.depth.0[l],
                nx: -ux,
                ny: -uy,
                cx: self.cx.0[l],
                cy: self.cy.0[l],
            };
            (PairWarmStart::contact(ux, uy), Some(geometry))
        } else {
            (PairWarmStart::COLD, None)
        })
    }
}

/// [`LANES`] pairs already in contact, each warm-started from its last normal: one common-normal
/// evaluation per lane — the first iteration of [`common_normal`] and its second-order finish,
/// the same generic code (`evaluate_normal`, `converged_normal`) instantiated for lanes, so a
/// lane's result is that function's bit for bit. A lane whose first iteration has not converged (the normal turned by more than
/// [`NORMAL_ANGLE_TOLERANCE`] since the last evaluation) is marked
/// so: the caller runs the scalar [`contact_ellipses`] on it, which starts from the same
/// normal and so repeats this first iteration exactly before going on.
///
/// A whole block of groups goes through memory ([`WarmLanesIn`], [`WarmLanesOut`]) in one call
/// that is not inlined: whole-lane loads and stores are what lets LLVM compile every operation
/// to one packed instruction, the inputs are in memory before the loop starts (no
/// store-to-load forwarding stall on gathered lanes), and the out-of-order core overlaps one
/// group's square roots and divisions with the next group's.
#[inline(never)]
pub fn warm_normals_x4(inp: &[WarmLanesIn], out: &mut [WarmLanesOut]) {
    for (i, o) in inp.iter().zip(out.iter_mut()) {
        warm_normals_lanes(i, o);
    }
}

/// [`warm_normals_x4`] compiled for AVX2 (four lanes per instruction), two groups per iteration
/// ([`F8`]; a last odd group alone): the same results, with the two groups' square roots and
/// divisions interleaved.
///
/// # Safety
/// The processor must run AVX2 ([`crate::core::lanes::avx2`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
pub fn warm_normals_x4_avx2(inp: &[WarmLanesIn], out: &mut [WarmLanesOut]) {
    let mut pairs_in = inp.chunks_exact(2);
    let mut pairs_out = out.chunks_exact_mut(2);
    for (i, o) in (&mut pairs_in).zip(&mut pairs_out) {
        let (o0, o1) = o.split_at_mut(1);
        warm_normals_two(&i[0], &i[1], &mut o0[0], &mut o1[0]);
    }
    for (i, o) in pairs_in.remainder().iter().zip(pairs_out.into_remainder()) {
        warm_normals_lanes(i, o);
    }
}

/// Two groups of [`warm_normals_lanes`] in one instruction stream ([`F8`] lanes): the same
/// operations lane by lane.
#[inline(always)]
fn warm_normals_two(
    a: &WarmLanesIn,
    b: &WarmLanesIn,
    oa: &mut WarmLanesOut,
    ob: &mut WarmLanesOut,
) {
    let j = F8::join;
    let m = |x: &ShapeMatrix<F4>, y: &ShapeMatrix<F4>| ShapeMatrix {
        m11: j(x.m11, y.m11),
        m12: j(x.m12, y.m12),
        m22: j(x.m22, y.m22),
        trace: j(x.trace, y.trace),
    };
    let (mi, mj) = (m(&a.mi, &b.mi), m(&a.mj, &b.mj));
    let (rx, ry, ux, uy) = (j(a.rx, b.rx), j(a.ry, b.ry), j(a.ux, b.ux), j(a.uy, b.uy));
    let e = evaluate_normal(&mi, &mj, rx, ry, ux, uy);
    let step = -e.d1 / e.d2;
    let (depth, ux, uy, cx, cy) = converged_normal(&e, &mi, &mj, ux, uy, step);
    let (d1, d2, step) = (e.d1.halves(), e.d2.halves(), step.halves());
    for (h, o) in [oa, ob].into_iter().enumerate() {
        let pick = |v: (F4, F4)| if h == 0 { v.0 } else { v.1 };
        (o.depth, o.ux, o.uy, o.cx, o.cy) = (
            pick(depth.halves()),
            pick(ux.halves()),
            pick(uy.halves()),
            pick(cx.halves()),
            pick(cy.halves()),
        );
        o.converged = converged_lanes(pick(d1), pick(d2), pick(step));
    }
}

/// Which lanes took a Newton step (f'' > 0 and a step within NORMAL_MAX_STEP) below the
/// tolerance: common_normal's convergence test, lane by lane, as a bit mask (bit l, lane l).
#[inline(always)]
fn converged_lanes(d1: F4, d2: F4, step: F4) -> u8 {
    let positive = F4::splat(0.0).lt_mask(d2);
    let small = d1.abs().lt_mask(NORMAL_MAX_STEP * d2);
    let tiny = step.abs().lt_mask(F4::splat(NORMAL_ANGLE_TOLERANCE));
    positive & small & tiny
}

#[inline(always)]
fn warm_normals_lanes(inp: &WarmLanesIn, out: &mut WarmLanesOut) {
    let WarmLanesIn { mi, mj, rx, ry, ux, uy } = *inp;
    // common_normal's first iteration, taken as converged; the flags below say where it was.
    let e = evaluate_normal(&mi, &mj, rx, ry, ux, uy);
    let step = -e.d1 / e.d2;
    (out.depth, out.ux, out.uy, out.cx, out.cy) = converged_normal(&e, &mi, &mj, ux, uy, step);
    out.converged = converged_lanes(e.d1, e.d2, step);
}

/// Contact of two ellipses with r = r_j − r_i (through the periodic image). Returns the updated
/// warm start and the contact geometry if they overlap. The caller has already checked that the
/// bounding circles (radii a_i, a_j) overlap.
#[inline(always)]
pub fn contact_ellipses(
    ei: &Ellipse,
    ej: &Ellipse,
    rx: f64,
    ry: f64,
    warm: PairWarmStart,
) -> (PairWarmStart, Option<ContactGeometry>) {
    let (ux0, uy0) = if warm.in_contact() {
        warm.normal()
    } else {
        // Separating-axis test on the centre line: h_i(r̂) + h_j(r̂) ≤ |r| means apart, i.e.
        // s_i + s_j ≤ |r|² with s = √(rᵀ M r). The square roots are taken only where the
        // sign of the test is too close to call without them, or for PW's cold start.
        let r2 = rx * rx + ry * ry;
        let qi = ei.quad(rx, ry);
        let qj = ej.quad(rx, ry);
        let verdict = centre_line_verdict(qi, qj, r2);
        if verdict == Some(true) {
            return (warm, None);
        }
        let lambda0 = if verdict == Some(false) && !warm.lambda().is_nan() {
            warm.lambda()
        } else {
            let si = qi.sqrt();
            let sj = qj.sqrt();
            // Coincident centres (r = 0, left here by the verdict) overlap: both sides of the
            // test vanish there.
            let coincident = r2 == 0.0;
            if !coincident && si + sj <= r2 {
                return (warm, None);
            }
            match (warm.lambda().is_nan(), coincident) {
                (true, false) => si / (si + sj),
                (true, true) => 0.5,
                (false, _) => warm.lambda(),
            }
        };
        let pw = perram_wertheim(ei, ej, rx, ry, lambda0);
        if !pw.overlap {
            return (PairWarmStart::apart(pw.lambda), None);
        }
        // First normal from the PW maximiser: u ∝ adj[(1−λ)M_i + λM_j] r.
        let l = pw.lambda;
        let l1 = 1.0 - l;
        let c11 = l1 * ei.m11 + l * ej.m11;
        let c12 = l1 * ei.m12 + l * ej.m12;
        let c22 = l1 * ei.m22 + l * ej.m22;
        let mut gx = c22 * rx - c12 * ry;
        let mut gy = -c12 * rx + c11 * ry;
        let norm = (gx * gx + gy * gy).sqrt();
        if norm > 0.0 && norm.is_finite() {
            gx /= norm;
            gy /= norm;
        } else {
            // Coincident centres: leave along i's minor axis, the shortest way out.
            let (ex, ey) = ei.major_axis();
            (gx, gy) = (-ey, ex);
        }
        (gx, gy)
    };
    let cn = common_normal(ei, ej, rx, ry, ux0, uy0);
    if cn.depth > 0.0 {
        let warm = PairWarmStart::contact(cn.ux, cn.uy);
        let geometry =
            ContactGeometry { overlap: cn.depth, nx: -cn.ux, ny: -cn.uy, cx: cn.cx, cy: cn.cy };
        (warm, Some(geometry))
    } else {
        (PairWarmStart::COLD, None)
    }
}

/// The centre-line separating-axis test fl(√qi + √qj) ≤ r2 decided without square roots where
/// its outcome is certain: `Some(true)` apart, `Some(false)` not apart, `None` too close to call
/// (or non-finite), when the caller takes the roots. In exact arithmetic √qi + √qj ≤ R ⇔
/// D = R² − qi − qj ≥ 0 and D² ≥ 4 qi qj. The margins (D beyond 10⁻⁶ R², D² against 4 qi qj
/// beyond 10⁻⁸ relative) exceed the rounding of both forms by six orders of magnitude, so a
/// verdict given here is the one the rooted test gives: results are bit-identical to always
/// taking the roots (the unit test `the_root_free_centre_line_test_agrees_with_the_rooted_one`).
/// "Beyond" is strict, so coincident centres (R = 0, where the margin vanishes and the rooted test
/// would wrongly say apart) are left to the caller.
#[inline(always)]
fn centre_line_verdict(qi: f64, qj: f64, r2: f64) -> Option<bool> {
    const D_MARGIN: f64 = 1e-6;
    const PRODUCT_MARGIN: f64 = 1e-8;
    let rr = r2 * r2;
    let d = rr - qi - qj;
    let four_q = 4.0 * qi * qj;
    if d < -D_MARGIN * rr {
        // qi + qj > R² already: √qi + √qj ≥ √(qi + qj) > R.
        return Some(false);
    }
    if d > D_MARGIN * rr {
        let d2 = d * d;
        if d2 >= four_q * (1.0 + PRODUCT_MARGIN) {
            return Some(true);
        }
        if d2 <= four_q * (1.0 - PRODUCT_MARGIN) {
            return Some(false);
        }
    }
    None
}

/// Whether ellipses i and j, each grown by `margin` (their parallel bodies, whose support
/// function is h + margin), are apart on the centre line: h_i(r̂) + h_j(r̂) + 2 margin ≤ |r|, that
/// is s_i + s_j + 2 margin |r| ≤ |r|² with s = √(rᵀ M r). If so, the ellipses are at least
/// 2 margin apart, and stay apart while no boundary point of either moves by `margin` (the
/// pruned pair list of docs/MODEL.md, "Broad phase"). The margin is taken 10⁻⁹ larger so that
/// rounding can only keep a pair, never drop one.
pub fn grown_apart_on_centre_line(
    ei: &Ellipse,
    ej: &Ellipse,
    rx: f64,
    ry: f64,
    margin: f64,
) -> bool {
    let r2 = rx * rx + ry * ry;
    let si = ei.quad(rx, ry).sqrt();
    let sj = ej.quad(rx, ry).sqrt();
    // Coincident centres overlap (both sides vanish at r = 0).
    r2 > 0.0 && si + sj + 2.0 * margin * (1.0 + 1e-9) * r2.sqrt() <= r2
}

/// Whether ellipses i and j, each grown by `margin`, are apart by the Perram–Wertheim test: the
/// second pruning test of the pair list, for the pairs that [`grown_apart_on_centre_line`]
/// keeps (side by side, they overlap on the centre line without touching). An ellipse scaled
/// about its centre by σ = 1 + margin/b contains its parallel body grown by `margin`: σ h(n) ≥
/// h(n) + margin for every direction n, since h(n) ≥ b. So the two bodies scaled by
/// σ = 1 + margin/min(b_i, b_j) contain both grown bodies, and they are apart when the
/// Perram–Wertheim function of the scaled pair, which is F at r/σ (F is quadratic in r and
/// scales as 1/σ² with the shape matrices), reaches 1 at some λ — a proof
/// ([`perram_wertheim`] stops at the first such λ). σ is taken 10⁻⁹ larger so that rounding can
/// only keep a pair.
pub fn grown_apart_scaled(ei: &Ellipse, ej: &Ellipse, rx: f64, ry: f64, margin: f64) -> bool {
    let sigma = (1.0 + margin / ei.b.min(ej.b)) * (1.0 + 1e-9);
    // F ≥ 1 is the solver's proof of separation (an overlap returns F < 1); it also refuses a NaN.
    perram_wertheim(ei, ej, rx / sigma, ry / sigma, 0.5).value >= 1.0
}

/// Contact of two discs of radii r_i, r_j with r = r_j − r_i: δ = r_i + r_j − |r|, exact.
#[inline]
pub fn contact_discs(radius_i: f64, radius_j: f64, rx: f64, ry: f64) -> Option<ContactGeometry> {
    let reach = radius_i + radius_j;
    let r2 = rx * rx + ry * ry;
    if r2 >= reach * reach {
        return None;
    }
    let d = r2.sqrt();
    let (ux, uy) = if d > 0.0 {
        let inv = 1.0 / d;
        (rx * inv, ry * inv)
    } else {
        (0.0, 1.0)
    };
    let overlap = reach - d;
    // Midpoint of the support points r_i + R_i u and r_j − R_j u.
    let lever = radius_i - 0.5 * overlap;
    Some(ContactGeometry { overlap, nx: -ux, ny: -uy, cx: ux * lever, cy: uy * lever })
}

#[cfg(test)]
mod tests;
