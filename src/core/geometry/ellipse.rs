//! An ellipse in the plane: centre r, major semi-axis a along e = (cos θ, sin θ), minor semi-axis
//! b ≤ a. Angles are counter-clockwise from +x.
//!
//! The shape matrix M = R(θ) diag(a², b²) R(θ)ᵀ describes the ellipse as {x : (x−r)ᵀ M⁻¹ (x−r) ≤ 1}.
//! Its support function (the half-width of the ellipse's projection on a unit direction n) is
//! h(n) = √(nᵀ M n) = √(a²(n·e)² + b²(n·e⊥)²), and the support point in direction n is
//! r + M n / h(n) (docs/MODEL.md, "Geometry").

use crate::core::lanes::Lane;

/// The shape matrix M = R(θ) diag(a², b²) R(θ)ᵀ as (M₁₁, M₁₂, M₂₂), from e = (cos θ, sin θ);
/// generic over [`Lane`] so that the particle pass's lanes share this one formula.
#[inline(always)]
pub fn shape_matrix<T: Lane>(a: T, b: T, cos: T, sin: T) -> (T, T, T) {
    let (a2, b2) = (a * a, b * b);
    (a2 * cos * cos + b2 * sin * sin, (a2 - b2) * cos * sin, a2 * sin * sin + b2 * cos * cos)
}

/// An ellipse with its shape matrix precomputed for contact queries, in 64 bytes (eight f64; 72
/// before, with the direction: the bodies' array is 11 % smaller, and the pair pass reads tr M
/// instead of recomputing it). The direction of the major axis is not stored (the pair pass
/// never needs it): [`Ellipse::major_axis`] derives it from M. Forcing 64-byte alignment on top,
/// so that a body is one cache line, measured 13 % slower (docs/BENCHMARKS.md).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct Ellipse {
    /// Centre x.
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Major semi-axis a.
    pub a: f64,
    /// Minor semi-axis b.
    pub b: f64,
    /// M₁₁ = a² cos²θ + b² sin²θ.
    pub m11: f64,
    /// M₁₂ = (a² − b²) cos θ sin θ.
    pub m12: f64,
    /// M₂₂ = a² sin²θ + b² cos²θ.
    pub m22: f64,
    /// tr M = a² + b².
    pub trace: f64,
}

impl Ellipse {
    /// An ellipse at (x, y) with semi-axes a ≥ b and major-axis angle θ.
    pub fn new(x: f64, y: f64, a: f64, b: f64, theta: f64) -> Self {
        let (sin, cos) = theta.sin_cos();
        Self::with_direction(x, y, a, b, cos, sin)
    }

    /// The same from the major-axis direction e = (cos θ, sin θ) (a unit vector).
    #[inline]
    pub fn with_direction(x: f64, y: f64, a: f64, b: f64, cos: f64, sin: f64) -> Self {
        let (m11, m12, m22) = shape_matrix(a, b, cos, sin);
        // tr M = a² + b², set once: the particle pass moves a body without touching it.
        Ellipse { x, y, a, b, m11, m12, m22, trace: a * a + b * b }
    }

    /// The major-axis direction ±e, from M − b²I = (a² − b²) e eᵀ (its larger column,
    /// normalised); (1, 0) for a disc. Its sign is not θ's.
    pub fn major_axis(&self) -> (f64, f64) {
        let b2 = self.b * self.b;
        let (c11, c22) = (self.m11 - b2, self.m22 - b2);
        let (ex, ey) = if c11 >= c22 { (c11, self.m12) } else { (self.m12, c22) };
        let norm = (ex * ex + ey * ey).sqrt();
        if norm > 0.0 && norm.is_finite() { (ex / norm, ey / norm) } else { (1.0, 0.0) }
    }

    /// det M = a² b².
    #[inline]
    pub fn det(&self) -> f64 {
        let ab = self.a * self.b;
        ab * ab
    }

    /// M v.
    #[inline]
    pub fn mul(&self, vx: f64, vy: f64) -> (f64, f64) {
        (self.m11 * vx + self.m12 * vy, self.m12 * vx + self.m22 * vy)
    }

    /// The quadratic form vᵀ M v.
    #[inline]
    pub fn quad(&self, vx: f64, vy: f64) -> f64 {
        self.m11 * vx * vx + 2.0 * self.m12 * vx * vy + self.m22 * vy * vy
    }

    /// vᵀ adj(M) v = det(M) · vᵀ M⁻¹ v, with adj(M) = [[M₂₂, −M₁₂], [−M₁₂, M₁₁]].
    #[inline]
    pub fn adj_quad(&self, vx: f64, vy: f64) -> f64 {
        self.m22 * vx * vx - 2.0 * self.m12 * vx * vy + self.m11 * vy * vy
    }

    /// Support function h(n) = √(nᵀ M n) for a unit vector n.
    #[inline]
    pub fn support(&self, nx: f64, ny: f64) -> f64 {
        self.quad(nx, ny).sqrt()
    }

    /// Support point r + M n / h(n) in direction n (unit).
    pub fn support_point(&self, nx: f64, ny: f64) -> (f64, f64) {
        let h = self.support(nx, ny);
        let (mx, my) = self.mul(nx, ny);
        (self.x + mx / h, self.y + my / h)
    }

    /// Point on the boundary at parameter t: r + a cos t e + b sin t e⊥, with e =
    /// [`Ellipse::major_axis`] and e⊥ = e turned by +90°.
    pub fn boundary_point(&self, t: f64) -> (f64, f64) {
        let (st, ct) = t.sin_cos();
        let (cos, sin) = self.major_axis();
        let bx = self.a * ct;
        let by = self.b * st;
        (self.x + cos * bx - sin * by, self.y + sin * bx + cos * by)
    }

    /// Whether the point p lies strictly inside: (p−r)ᵀ M⁻¹ (p−r) < 1.
    pub fn contains(&self, px: f64, py: f64) -> bool {
        self.adj_quad(px - self.x, py - self.y) < self.det()
    }

    /// Area π a b.
    pub fn area(&self) -> f64 {
        std::f64::consts::PI * self.a * self.b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn support_matches_boundary_extent() {
        let e = Ellipse::new(0.3, -0.2, 1.5, 0.5, 0.7);
        for k in 0..16 {
            let phi = k as f64 * 0.4;
            let (nx, ny) = (phi.cos(), phi.sin());
            let h = e.support(nx, ny);
            // The support is the maximum projection of boundary points.
            let mut best = f64::MIN;
            for m in 0..20000 {
                let (px, py) = e.boundary_point(m as f64 * std::f64::consts::TAU / 20000.0);
                best = best.max((px - e.x) * nx + (py - e.y) * ny);
            }
            assert!((h - best).abs() < 1e-7, "{h} {best}");
            let (sx, sy) = e.support_point(nx, ny);
            assert!(((sx - e.x) * nx + (sy - e.y) * ny - h).abs() < 1e-12);
            // The support point lies on the boundary.
            assert!((e.adj_quad(sx - e.x, sy - e.y) / e.det() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn the_major_axis_is_recovered_from_the_shape_matrix() {
        for k in 0..64 {
            let theta = -7.0 + 0.23 * k as f64;
            let e = Ellipse::new(0.0, 0.0, 1.5, 0.5, theta);
            let (ex, ey) = e.major_axis();
            // ±(cos θ, sin θ): parallel to it, and of unit length.
            assert!((ex * theta.sin() - ey * theta.cos()).abs() < 1e-12, "θ = {theta}");
            assert!((ex * ex + ey * ey - 1.0).abs() < 1e-12);
        }
        assert_eq!(Ellipse::new(0.0, 0.0, 0.5, 0.5, 0.7).major_axis(), (1.0, 0.0));
        assert_eq!(std::mem::size_of::<Ellipse>(), 64);
    }
}
