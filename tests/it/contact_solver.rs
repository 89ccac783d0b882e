//! docs/MODEL.md check 4: the contact solver's overlap δn against a brute-force fine polygon, for
//! δn/d from 10⁻⁶ to 10⁻² (required relative error ≤ 10⁻³), over aspect ratios 1.5–10 and many
//! relative orientations; and the disc limit.

use arrest::core::geometry::Ellipse;
use arrest::core::geometry::narrow_phase::{
    PairWarmStart, contact_discs, contact_ellipses, perram_wertheim,
};
use arrest::core::rng::Rng;
use std::f64::consts::TAU;

/// Vertices of an inscribed polygon with m vertices (counter-clockwise), relative to the centre.
fn polygon(e: &Ellipse, m: usize) -> Vec<(f64, f64)> {
    (0..m)
        .map(|k| {
            let (px, py) = e.boundary_point(TAU * k as f64 / m as f64);
            (px - e.x, py - e.y)
        })
        .collect()
}

/// Support vertex index of polygon `v` in direction d, climbing from `start`.
fn climb(v: &[(f64, f64)], d: (f64, f64), start: usize) -> usize {
    let m = v.len();
    let dot = |k: usize| v[k].0 * d.0 + v[k].1 * d.1;
    let mut p = start;
    loop {
        let next = (p + 1) % m;
        if dot(next) > dot(p) {
            p = next;
        } else {
            return p;
        }
    }
}

fn argmax(v: &[(f64, f64)], d: (f64, f64)) -> usize {
    (0..v.len())
        .max_by(|&a, &b| (v[a].0 * d.0 + v[a].1 * d.1).total_cmp(&(v[b].0 * d.0 + v[b].1 * d.1)))
        .unwrap()
}

/// Penetration depth of two convex polygons A (around r_i) and B (around r_j), r = r_j − r_i:
/// the distance from r to the boundary of the Minkowski sum A ⊕ (−B), whose edge normals are
/// those of A and the negated ones of B: min over those d of h_A(d) + h_B(−d) − d·r.
fn polygon_depth(a: &[(f64, f64)], b: &[(f64, f64)], r: (f64, f64)) -> f64 {
    let mut best = f64::MAX;
    for (own, other, sign) in [(a, b, 1.0), (b, a, -1.0)] {
        let m = own.len();
        let mut ptr = None;
        for k in 0..m {
            let (p, q) = (own[k], own[(k + 1) % m]);
            let (ex, ey) = (q.0 - p.0, q.1 - p.1);
            let len = (ex * ex + ey * ey).sqrt();
            let n = (ey / len, -ex / len); // outward normal of this edge of `own`
            let h_own = p.0 * n.0 + p.1 * n.1;
            let minus = (-n.0, -n.1);
            let s = match ptr {
                None => argmax(other, minus),
                Some(s) => climb(other, minus, s),
            };
            ptr = Some(s);
            let h_other = other[s].0 * minus.0 + other[s].1 * minus.1;
            // Direction d = sign·n; h_K(d) = h_own(n) + h_other(−n) for either assignment.
            let d = (sign * n.0, sign * n.1);
            best = best.min(h_own + h_other - (d.0 * r.0 + d.1 * r.1));
        }
    }
    best
}

/// Distance along `dir` at which the ellipses touch (bisection on the Perram–Wertheim test).
fn touching_distance(ei: &Ellipse, ej: &Ellipse, dir: (f64, f64)) -> f64 {
    let (mut lo, mut hi) = (0.0, ei.a + ej.a + 1.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if perram_wertheim(ei, ej, mid * dir.0, mid * dir.1, 0.5).overlap {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn overlap_matches_a_fine_polygon_from_1e_minus_6_to_1e_minus_2() {
    let vertices = 1 << 20;
    let mut rng = Rng::new(2024);
    let mut worst: f64 = 0.0;
    let mut cases = 0;
    for alpha in [1.5, 3.0, 10.0] {
        for _ in 0..3 {
            let ai = rng.range(0.6, 1.2);
            let aj = rng.range(0.6, 1.2);
            let ei = Ellipse::new(0.0, 0.0, ai, ai / alpha, rng.range(0.0, TAU));
            let ej0 = Ellipse::new(0.0, 0.0, aj, aj / alpha, rng.range(0.0, TAU));
            let pa = polygon(&ei, vertices);
            let pb = polygon(&ej0, vertices);
            let phi = rng.range(0.0, TAU);
            let dir = (phi.cos(), phi.sin());
            let touch = touching_distance(&ei, &ej0, dir);
            for depth in [1e-6, 1e-5, 1e-4, 1e-3, 1e-2] {
                // d̄ = 1: move the pair `depth` closer than touching along the centre line.
                let s = touch - depth;
                let r = (s * dir.0, s * dir.1);
                let ej = Ellipse { x: r.0, y: r.1, ..ej0 };
                let (_, g) = contact_ellipses(&ei, &ej, r.0, r.1, PairWarmStart::COLD);
                let g = g.unwrap_or_else(|| panic!("α = {alpha}, depth {depth}: no contact found"));
                let reference = polygon_depth(&pa, &pb, r);
                let rel = (g.overlap - reference).abs() / reference;
                assert!(
                    rel <= 1e-3,
                    "α = {alpha}, δ/d ≈ {depth}: solver {} vs polygon {reference} (rel {rel:.2e})",
                    g.overlap
                );
                worst = worst.max(rel);
                cases += 1;
            }
        }
    }
    assert_eq!(cases, 45);
    eprintln!("worst relative error over {cases} cases: {worst:.2e}");
}

#[test]
fn disc_limit_is_exact() {
    let mut rng = Rng::new(5);
    for _ in 0..1000 {
        let (ri, rj) = (rng.range(0.25, 0.75), rng.range(0.25, 0.75));
        let phi = rng.range(0.0, TAU);
        let d = rng.range(0.0, ri + rj);
        let (rx, ry) = (d * phi.cos(), d * phi.sin());
        let g = contact_discs(ri, rj, rx, ry).unwrap();
        let exact = ri + rj - (rx * rx + ry * ry).sqrt();
        assert!((g.overlap - exact).abs() <= 4.0 * f64::EPSILON);
        // The ellipse solver at α = 1 agrees.
        let ei = Ellipse::new(0.0, 0.0, ri, ri, rng.range(0.0, TAU));
        let ej = Ellipse::new(rx, ry, rj, rj, rng.range(0.0, TAU));
        if exact > 1e-9 {
            let (_, ge) = contact_ellipses(&ei, &ej, rx, ry, PairWarmStart::COLD);
            let ge = ge.unwrap();
            assert!((ge.overlap - exact).abs() < 1e-12, "{} {exact}", ge.overlap);
        }
    }
}

/// The warm-started path, the one every persisting contact takes: carry the pair's warm start
/// through a sequence of small rotations and translations (a sheared contact that slides round
/// the tips and back) and compare each overlap with a cold solve and with the fine polygon.
#[test]
fn warm_started_contact_follows_the_polygon_over_a_sequence_of_small_moves() {
    let vertices = 1 << 18;
    let mut rng = Rng::new(77);
    let mut worst: f64 = 0.0;
    let mut warm_steps = 0;
    for alpha in [1.5, 3.0, 10.0] {
        let (ai, aj) = (rng.range(0.6, 1.2), rng.range(0.6, 1.2));
        let (mut thi, mut thj) = (rng.range(0.0, TAU), rng.range(0.0, TAU));
        let mut phi = rng.range(0.0, TAU);
        let mut warm = PairWarmStart::COLD;
        for step in 0..120 {
            // Small moves: the pair's direction and both angles change by up to ~0.03 rad per
            // step, and the depth sweeps 10⁻⁴ → 10⁻² → 10⁻⁴.
            phi += 0.02 + 0.01 * rng.range(-1.0, 1.0);
            thi += 0.03 * rng.range(-1.0, 1.0);
            thj -= 0.01 + 0.02 * rng.range(-1.0, 1.0);
            let depth = 10f64.powf(-4.0 + 2.0 * (1.0 - ((step as f64 - 60.0) / 60.0).abs()));
            let ei = Ellipse::new(0.0, 0.0, ai, ai / alpha, thi);
            let ej0 = Ellipse::new(0.0, 0.0, aj, aj / alpha, thj);
            let dir = (phi.cos(), phi.sin());
            let s = touching_distance(&ei, &ej0, dir) - depth;
            let r = (s * dir.0, s * dir.1);
            let ej = Ellipse { x: r.0, y: r.1, ..ej0 };
            let took_warm = warm.in_contact();
            let (next, g) = contact_ellipses(&ei, &ej, r.0, r.1, warm);
            let g = g.unwrap_or_else(|| panic!("α = {alpha}, step {step}: contact lost"));
            let (_, cold) = contact_ellipses(&ei, &ej, r.0, r.1, PairWarmStart::COLD);
            let cold = cold.unwrap();
            assert!(
                (g.overlap - cold.overlap).abs() <= 1e-9 * cold.overlap
                    && (g.nx - cold.nx).abs() < 1e-7
                    && (g.ny - cold.ny).abs() < 1e-7,
                "α = {alpha}, step {step}: warm {g:?} vs cold {cold:?}"
            );
            if step % 12 == 0 {
                let reference = polygon_depth(&polygon(&ei, vertices), &polygon(&ej0, vertices), r);
                let rel = (g.overlap - reference).abs() / reference;
                assert!(
                    rel <= 1e-3,
                    "α = {alpha}, step {step}, δ ≈ {depth:.1e}: warm {} vs polygon {reference}",
                    g.overlap
                );
                worst = worst.max(rel);
            }
            warm_steps += took_warm as usize;
            warm = next;
        }
    }
    // Every step but the first of each sequence took the warm path.
    assert_eq!(warm_steps, 3 * 119);
    eprintln!("worst relative error against the polygon: {worst:.2e}");
}
