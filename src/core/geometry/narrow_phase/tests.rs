//! Unit tests of the narrow phase: the disc limit, the common normal against a brute-force
//! minimum translation distance, separated pairs, and the batched warm kernel against the
//! scalar path bit for bit.

use super::*;
use std::f64::consts::PI;

fn brute_force_mtd(ei: &Ellipse, ej: &Ellipse, rx: f64, ry: f64) -> f64 {
    // min over unit n of h_i(n) + h_j(n) − n·r, on a fine grid then golden-section refined.
    let f = |phi: f64| {
        let (s, c) = phi.sin_cos();
        ei.support(c, s) + ej.support(c, s) - (c * rx + s * ry)
    };
    let m = 20000;
    let mut best = (f64::MAX, 0.0);
    for k in 0..m {
        let phi = k as f64 * 2.0 * PI / m as f64;
        let v = f(phi);
        if v < best.0 {
            best = (v, phi);
        }
    }
    let (mut a, mut b) = (best.1 - 2.0 * PI / m as f64, best.1 + 2.0 * PI / m as f64);
    for _ in 0..100 {
        let m1 = a + (b - a) * 0.381966;
        let m2 = a + (b - a) * 0.618034;
        if f(m1) < f(m2) {
            b = m2;
        } else {
            a = m1;
        }
    }
    f(0.5 * (a + b))
}

#[test]
fn disc_limit_of_the_ellipse_solver() {
    let ei = Ellipse::new(0.0, 0.0, 0.5, 0.5, 0.3);
    let ej = Ellipse::new(0.9, 0.2, 0.45, 0.45, 1.1);
    let (rx, ry) = (0.9, 0.2);
    let (_, g) = contact_ellipses(&ei, &ej, rx, ry, PairWarmStart::COLD);
    let g = g.expect("overlap");
    let exact = 0.95 - (rx * rx + ry * ry).sqrt();
    assert!((g.overlap - exact).abs() < 1e-12, "{} {}", g.overlap, exact);
    let d = contact_discs(0.5, 0.45, rx, ry).unwrap();
    assert!((d.overlap - exact).abs() < 1e-15);
    assert!((g.nx - d.nx).abs() < 1e-9 && (g.ny - d.ny).abs() < 1e-9);
}

#[test]
fn common_normal_matches_brute_force_mtd() {
    let ei = Ellipse::new(0.0, 0.0, 1.2, 0.4, 0.35);
    for (k, theta_j) in [0.0, 0.7, 1.5, 2.9].into_iter().enumerate() {
        let ej = Ellipse::new(0.0, 0.0, 0.9, 0.3, theta_j);
        let dir = 0.3 + k as f64;
        let (dx, dy) = (dir.cos(), dir.sin());
        // Find the touching distance along dir by bisection on the PW test, then overlap a bit.
        let (mut lo, mut hi) = (0.0, 3.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            let pw = perram_wertheim(&ei, &ej, mid * dx, mid * dy, 0.5);
            if pw.overlap { lo = mid } else { hi = mid }
        }
        let dist = lo - 1e-3;
        let (rx, ry) = (dist * dx, dist * dy);
        let (_, g) = contact_ellipses(&ei, &ej, rx, ry, PairWarmStart::COLD);
        let g = g.expect("overlap");
        let bf = brute_force_mtd(&ei, &ej, rx, ry);
        assert!((g.overlap - bf).abs() < 1e-9 * bf.max(1e-6) + 1e-13, "{} {}", g.overlap, bf);
    }
}

#[test]
fn separated_pairs_are_not_contacts() {
    let ei = Ellipse::new(0.0, 0.0, 1.0, 0.3, 0.0);
    let ej = Ellipse::new(0.0, 0.0, 1.0, 0.3, 0.0);
    // Side by side, 0.61 apart: gap 0.01.
    assert!(contact_ellipses(&ei, &ej, 0.0, 0.61, PairWarmStart::COLD).1.is_none());
    // Tip to tip, gap 0.01.
    assert!(contact_ellipses(&ei, &ej, 2.01, 0.0, PairWarmStart::COLD).1.is_none());
    let g = contact_ellipses(&ei, &ej, 1.99, 0.0, PairWarmStart::COLD).1.unwrap();
    assert!((g.overlap - 0.01).abs() < 1e-12);
    assert!((g.nx + 1.0).abs() < 1e-12 && g.ny.abs() < 1e-12);
    assert!((g.cx - 0.995).abs() < 1e-12);
}

#[test]
fn batched_warm_contacts_match_the_scalar_path_bit_for_bit() {
    use crate::core::rng::Rng;
    let mut rng = Rng::new(11);
    let (mut inputs, mut cases) = (Vec::new(), Vec::new());
    let mut lanes = WarmLanesIn::default();
    // An odd number of groups: the AVX2 kernel takes them two at a time ([`F8`]) and the
    // last one alone.
    while cases.len() < LANES * 63 {
        // A random overlapping pair, solved cold, then moved slightly: the warm start of a
        // persisting contact one step later.
        let ei =
            Ellipse::new(0.0, 0.0, rng.range(0.5, 1.5), rng.range(0.2, 0.5), rng.range(-3.0, 3.0));
        let (a, b) = (rng.range(0.5, 1.5), rng.range(0.2, 0.5));
        let dir = rng.range(-3.0, 3.0);
        let dist = rng.range(0.5, 1.5);
        let (rx, ry) = (dist * dir.cos(), dist * dir.sin());
        let tj = rng.range(-3.0, 3.0);
        let ej = Ellipse::new(rx, ry, a, b, tj);
        let (warm, g) = contact_ellipses(&ei, &ej, rx, ry, PairWarmStart::COLD);
        if g.is_none() {
            continue;
        }
        let nudge = rng.range(-1e-6, 1e-6);
        let ej = Ellipse::new(rx + nudge, ry, a, b, tj + nudge);
        let l = cases.len() % LANES;
        lanes.set(l, &ei, &ej, rx + nudge, ry, warm.normal());
        cases.push((ei, ej, rx + nudge, ry, warm));
        if l == LANES - 1 {
            inputs.push(lanes);
        }
    }
    let mut out = vec![WarmLanesOut::default(); inputs.len()];
    warm_normals_x4(&inputs, &mut out);
    let mut builds = vec![out.clone()];
    #[cfg(target_arch = "x86_64")]
    if crate::core::lanes::avx2() {
        let mut avx = vec![WarmLanesOut::default(); inputs.len()];
        // SAFETY: avx2() checked that this processor runs AVX2.
        #[allow(unsafe_code)]
        unsafe {
            warm_normals_x4_avx2(&inputs, &mut avx)
        };
        builds.push(avx);
    }
    for build in &builds {
        let mut converged = 0;
        for (q, (ei, ej, rx, ry, warm)) in cases.iter().enumerate() {
            let Some(lane) = build[q / LANES].lane(q % LANES) else { continue };
            converged += 1;
            let scalar = contact_ellipses(ei, ej, *rx, *ry, *warm);
            let bits = |r: &(PairWarmStart, Option<ContactGeometry>)| {
                let g = r.1.map(|g| [g.overlap, g.nx, g.ny, g.cx, g.cy].map(f64::to_bits));
                (r.0.to_words().map(f64::to_bits), g)
            };
            assert_eq!(bits(&lane), bits(&scalar), "case {q}");
        }
        // Nearly every persisting contact is done in one batched evaluation.
        assert!(converged > cases.len() * 9 / 10, "{converged} of {}", cases.len());
    }
}

/// The root-free centre-line test gives the rooted test's verdict wherever it gives one: random
/// pairs of quadratic forms and centre distances over eight decades, and cases built within
/// 10⁻¹⁶ to 10⁻³ (relative) of the boundary √qi + √qj = r2 on either side.
#[test]
fn the_root_free_centre_line_test_agrees_with_the_rooted_one() {
    use crate::core::rng::Rng;
    let mut rng = Rng::new(5);
    let rooted = |qi: f64, qj: f64, r2: f64| qi.sqrt() + qj.sqrt() <= r2;
    let (mut decided, mut total) = (0, 0);
    for _ in 0..200_000 {
        let scale = 10f64.powf(rng.range(-4.0, 4.0));
        let qi = scale * rng.uniform();
        let qj = scale * rng.uniform() * 10f64.powf(rng.range(-3.0, 0.0));
        let boundary = qi.sqrt() + qj.sqrt();
        let r2 = if rng.uniform() < 0.5 {
            boundary * rng.range(0.5, 1.5)
        } else {
            let side = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
            boundary * (1.0 + side * 10f64.powf(rng.range(-16.0, -3.0)))
        };
        total += 1;
        if let Some(apart) = centre_line_verdict(qi, qj, r2) {
            decided += 1;
            assert_eq!(apart, rooted(qi, qj, r2), "qi {qi:e}, qj {qj:e}, r2 {r2:e}");
        }
    }
    // Most cases are decided without roots (else the shortcut would buy nothing); the rest
    // lie within the margins.
    assert!(decided > total / 2, "{decided} of {total} decided");
    assert_eq!(centre_line_verdict(f64::NAN, 1.0, 1.0), None);
    // Coincident centres: not decided here (the rooted test's "apart" is wrong at r = 0; see
    // `coincident_centres_overlap_by_the_smallest_sum_of_supports`).
    assert_eq!(centre_line_verdict(0.0, 0.0, 0.0), None);
}

/// A pair proven apart at its last λ by [`apart_at`] gets from the full solver exactly what the
/// pair pass then writes without solving, `(PairWarmStart::apart(λ), None)`: random pairs near
/// touching (within their bounding circles, apart or overlapping), each with the λ of a solve a
/// little earlier, as the pair pass sees them one step later.
#[test]
fn a_pair_apart_at_its_last_lambda_is_what_the_solver_returns() {
    use crate::core::rng::Rng;
    let mut rng = Rng::new(23);
    let (mut proven, mut near, mut touching) = (0, 0, 0);
    for _ in 0..20_000 {
        let ei =
            Ellipse::new(0.0, 0.0, rng.range(0.5, 1.5), rng.range(0.2, 0.5), rng.range(-3.0, 3.0));
        let (a, b) = (rng.range(0.5, 1.5), rng.range(0.2, 0.5));
        let dir = rng.range(-3.0, 3.0);
        let dist = rng.range(0.3, 1.0) * (ei.a + a);
        let (rx, ry) = (dist * dir.cos(), dist * dir.sin());
        let tj = rng.range(-3.0, 3.0);
        let ej = Ellipse::new(rx, ry, a, b, tj);
        let (warm, g) = contact_ellipses(&ei, &ej, rx, ry, PairWarmStart::COLD);
        let lambda = warm.lambda();
        if g.is_some() || !(lambda > 0.0 && lambda < 1.0) {
            continue;
        }
        // One step later: moved and turned a little, towards or away.
        let step = rng.range(-1e-2, 1e-2);
        let (rx, ry) = (rx * (1.0 + step), ry);
        let ej = Ellipse::new(rx, ry, a, b, tj + step);
        near += 1;
        let solved = contact_ellipses(&ei, &ej, rx, ry, warm);
        touching += solved.1.is_some() as usize;
        // The verdict without the division is the one with it, F(λ) ≥ 1.
        let c = PwCoefficients::of(&PwBody::of(&ei), &PwBody::of(&ej), rx, ry);
        assert_eq!(apart_at(&ei, &ej, rx, ry, lambda), c.value(lambda).3 >= 1.0);
        if apart_at(&ei, &ej, rx, ry, lambda) {
            proven += 1;
            let expected = PairWarmStart::apart(lambda).to_words().map(f64::to_bits);
            assert_eq!(solved.0.to_words().map(f64::to_bits), expected);
            assert!(solved.1.is_none());
        }
    }
    // Most such pairs are decided by the one evaluation (else it would buy nothing).
    assert!(proven > near * 3 / 4, "{proven} of {near}");
    // And the sample holds pairs that touch one step later, which must not be proven apart.
    assert!(touching > 0, "{touching} of {near} touching");
}

/// Exactly touching (F(λ) = 1 with every operation exact: two unit circles two apart, λ = 1/2,
/// and the same pair of axis-aligned 2:1 ellipses tip to tip, λ = 1/2): [`apart_at`] says apart,
/// as [`perram_wertheim`]'s F ≥ 1 does; a strict comparison would send the pair to the solver.
/// A hair closer, neither is apart.
#[test]
fn a_pair_exactly_touching_at_its_lambda_is_apart() {
    for (a, b, dist) in [(1.0, 1.0, 2.0), (2.0, 1.0, 4.0)] {
        let ei = Ellipse::new(0.0, 0.0, a, b, 0.0);
        let ej = Ellipse::new(dist, 0.0, a, b, 0.0);
        let c = PwCoefficients::of(&PwBody::of(&ei), &PwBody::of(&ej), dist, 0.0);
        let (numerator, d) = c.numerator_and_determinant(0.5);
        assert_eq!(numerator, d, "the case is exact: N = D at λ = 1/2 (a = {a}, b = {b})");
        assert!(apart_at(&ei, &ej, dist, 0.0, 0.5), "touching pair not apart (a = {a})");
        let closer = dist.next_down();
        let ej = Ellipse::new(closer, 0.0, a, b, 0.0);
        assert!(!apart_at(&ei, &ej, closer, 0.0, 0.5), "overlapping pair apart (a = {a})");
    }
}

/// The lemma behind [`apart_at`]'s test without a division: for a finite D > 0, fl(N/D) ≥ 1
/// exactly when N ≥ D, checked where it could fail, at N one ulp either side of D, over D across
/// many binades (powers of two among them, where the gap below D is half the gap above), and at
/// random, zero, infinite and NaN N.
#[test]
fn a_rounded_quotient_reaches_one_exactly_when_the_numerator_reaches_the_denominator() {
    use crate::core::rng::Rng;
    let mut rng = Rng::new(5);
    for _ in 0..100_000 {
        let binade = 2f64.powi(rng.range(-60.0, 60.0) as i32);
        for d in [rng.range(1.0, 2.0) * binade, binade] {
            let random = d * rng.range(0.5, 1.5);
            for n in [d, d.next_down(), d.next_up(), random, 0.0, f64::INFINITY, f64::NAN] {
                assert_eq!(n / d >= 1.0, n >= d, "N = {n:e}, D = {d:e}");
            }
        }
    }
}

/// Coincident centres (r = 0, a degenerate start such as two particles placed on one point):
/// the pair overlaps by the minimum of h_i(u) + h_j(u), and the normal starts along i's minor
/// axis. For equal directions that is b_i + b_j along the common minor axis.
#[test]
fn coincident_centres_overlap_by_the_smallest_sum_of_supports() {
    let theta = 0.4;
    let ei = Ellipse::new(1.0, 2.0, 0.9, 0.3, theta);
    let ej = Ellipse::new(1.0, 2.0, 0.6, 0.2, theta);
    let (warm, g) = contact_ellipses(&ei, &ej, 0.0, 0.0, PairWarmStart::COLD);
    let g = g.expect("coincident ellipses overlap");
    assert!(warm.in_contact());
    assert!((g.overlap - 0.5).abs() < 1e-12, "overlap {} against b_i + b_j = 0.5", g.overlap);
    let (ex, ey) = (theta.cos(), theta.sin());
    assert!((g.nx * ex + g.ny * ey).abs() < 1e-9, "the normal is along the minor axis");
    assert!((g.nx.hypot(g.ny) - 1.0).abs() < 1e-12);
    // The pruned pair list keeps such a pair.
    assert!(!grown_apart_on_centre_line(&ei, &ej, 0.0, 0.0, 0.05));
    // Different directions: the brute-force minimum of h_i + h_j.
    let ej = Ellipse::new(1.0, 2.0, 0.6, 0.2, 1.3);
    let (_, g) = contact_ellipses(&ei, &ej, 0.0, 0.0, PairWarmStart::COLD);
    let g = g.expect("coincident ellipses overlap");
    let mtd = brute_force_mtd(&ei, &ej, 0.0, 0.0);
    assert!((g.overlap - mtd).abs() < 1e-9, "overlap {} against {mtd}", g.overlap);
}

/// The second pruning test proves what it claims: whenever `grown_apart_scaled` says two
/// ellipses grown by `margin` are apart, their gap (the support-function distance, brute force)
/// exceeds 2 margin; and it drops pairs the centre-line test keeps, which is what it is for.
/// Fails if σ is built from the larger minor semi-axis (checked: some side-by-side pairs of
/// unequal ellipses are then dropped closer than 2 margin).
#[test]
fn the_scaled_perram_wertheim_test_drops_only_pairs_farther_apart_than_the_margins() {
    use crate::core::rng::Rng;
    let mut rng = Rng::new(11);
    let (mut dropped, mut beyond_centre_line) = (0, 0);
    for _ in 0..3000 {
        let body = |rng: &mut Rng| {
            let a = rng.range(0.5, 1.2);
            Ellipse::new(0.0, 0.0, a, a / rng.range(1.0, 4.0), rng.range(0.0, PI))
        };
        let (ei, ej) = (body(&mut rng), body(&mut rng));
        let margin = rng.range(0.005, 0.1);
        let phi = rng.range(0.0, 2.0 * PI);
        // Centre distances from overlapping to well apart on the line of centres.
        let d = rng.range(ei.b + ej.b, ei.a + ej.a + 4.0 * margin);
        let (rx, ry) = (d * phi.cos(), d * phi.sin());
        if !grown_apart_scaled(&ei, &ej, rx, ry, margin) {
            continue;
        }
        dropped += 1;
        let gap = -brute_force_mtd(&ei, &ej, rx, ry);
        assert!(
            gap > 2.0 * margin,
            "gap {gap} ≤ 2 × margin {margin}: {ei:?} {ej:?} r ({rx}, {ry})"
        );
        if !grown_apart_on_centre_line(&ei, &ej, rx, ry, margin) {
            beyond_centre_line += 1;
        }
    }
    assert!(dropped > 300, "{dropped} pairs dropped");
    assert!(beyond_centre_line > 50, "{beyond_centre_line} dropped that the centre line keeps");
}
