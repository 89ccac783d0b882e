//! docs/MODEL.md checks 3, 4 (antisymmetry, periodic images) and 5: two ellipses pushed together,
//! the contact solver's symmetries, and Coulomb friction.

use crate::common::*;
use arrest::core::geometry::Ellipse;
use arrest::core::geometry::narrow_phase::{PairWarmStart, contact_ellipses};
use arrest::core::rng::Rng;
use arrest::core::{Dof, Drive, Particle, System, WallRow, WallsSpec};

/// Push particles 0 and 1 together with ±F along the unit vector (ux, uy) from 0 to 1, and check
/// the overlap δ(t) = (F/k_n)(1 − e^{−k_n (μ_0 + μ_1) t}) (μ the mobilities along the line) and the
/// equilibrium centre distance `contact_distance − F/k_n`.
fn pushed_pair(
    p0: Particle,
    p1: Particle,
    u: (f64, f64),
    mobility_sum: impl Fn(&System) -> f64,
    contact_distance: f64,
) {
    let force = 1.0;
    let alpha = p0.a / p0.b;
    let mut s = free_system(params(alpha, 1e3, 0.0, 0.01), 30.0, &[p0, p1], Drive::None);
    let kn = s.derived().normal_stiffness;
    let rate = kn * mobility_sum(&s);
    s.set_external_force(Some(vec![
        Dof { x: force * u.0, y: force * u.1, theta: 0.0 },
        Dof { x: -force * u.0, y: -force * u.1, theta: 0.0 },
    ]))
    .unwrap();
    let overlap = |s: &mut System| s.evaluated().contacts().map(|c| c.overlap).sum::<f64>();
    for target in [0.5, 1.0, 3.0] {
        while s.time() * rate < target {
            s.step().unwrap();
        }
        let expect = force / kn * (1.0 - (-rate * s.time()).exp());
        let got = overlap(&mut s);
        assert!(
            (got - expect).abs() < 2e-5 * force / kn,
            "t·rate = {}: δ = {got}, expected {expect}",
            s.time() * rate
        );
    }
    while s.time() * rate < 40.0 {
        s.step().unwrap();
    }
    let q = s.positions();
    let dist = ((q[1].x - q[0].x).powi(2) + (q[1].y - q[0].y).powi(2)).sqrt();
    let expect = contact_distance - force / kn;
    assert!((dist - expect).abs() < 1e-9, "distance {dist}, expected {expect}");
    // Symmetric configurations do not rotate.
    assert!(
        q[0].theta.abs() % std::f64::consts::FRAC_PI_2 < 1e-9
            || (q[0].theta.abs() % std::f64::consts::FRAC_PI_2 - std::f64::consts::FRAC_PI_2).abs()
                < 1e-9
    );
}

#[test]
fn tip_to_tip_equilibrium_and_relaxation() {
    let (a, alpha) = (0.9, 3.0);
    pushed_pair(
        ellipse(10.0, 5.0, 0.0, a, alpha),
        ellipse(10.0 + 2.0 * a, 5.0, 0.0, a, alpha),
        (1.0, 0.0),
        |s| 2.0 * s.derived().mobility_major,
        2.0 * a,
    );
}

#[test]
fn side_by_side_equilibrium_and_relaxation() {
    let (a, alpha) = (0.9, 3.0);
    let b = a / alpha;
    pushed_pair(
        ellipse(10.0, 5.0, 0.0, a, alpha),
        ellipse(10.0, 5.0 + 2.0 * b, 0.0, a, alpha),
        (0.0, 1.0),
        |s| 2.0 * s.derived().mobility_minor,
        2.0 * b,
    );
}

#[test]
fn t_shape_equilibrium_and_relaxation() {
    let (a, alpha) = (0.9, 3.0);
    let b = a / alpha;
    // Particle 0 lies along x; particle 1 stands on its side, tip down.
    pushed_pair(
        ellipse(10.0, 5.0, 0.0, a, alpha),
        ellipse(10.0, 5.0 + b + a, std::f64::consts::FRAC_PI_2, a, alpha),
        (0.0, 1.0),
        |s| s.derived().mobility_minor + s.derived().mobility_major,
        a + b,
    );
}

#[test]
fn contact_solver_is_antisymmetric_under_exchange() {
    let mut rng = Rng::new(11);
    let mut checked = 0;
    while checked < 500 {
        let ei = Ellipse::new(0.0, 0.0, rng.range(0.5, 1.3), 0.0, 0.0);
        let ei = Ellipse::new(0.0, 0.0, ei.a, ei.a / 3.0, rng.range(0.0, 6.3));
        let aj = rng.range(0.5, 1.3);
        let (rx, ry) = (rng.range(-2.0, 2.0), rng.range(-2.0, 2.0));
        let ej = Ellipse::new(rx, ry, aj, aj / 3.0, rng.range(0.0, 6.3));
        let (_, gij) = contact_ellipses(&ei, &ej, rx, ry, PairWarmStart::COLD);
        let (_, gji) = contact_ellipses(&ej, &ei, -rx, -ry, PairWarmStart::COLD);
        match (gij, gji) {
            (Some(a), Some(b)) => {
                assert!((a.overlap - b.overlap).abs() < 1e-12 * (1.0 + a.overlap));
                assert!((a.nx + b.nx).abs() < 1e-9 && (a.ny + b.ny).abs() < 1e-9);
                // Same absolute contact point: c − r_i = (c − r_j) + r.
                assert!((a.cx - (b.cx + rx)).abs() < 1e-9 && (a.cy - (b.cy + ry)).abs() < 1e-9);
                checked += 1;
            }
            (None, None) => {}
            (a, b) => {
                // Only a pair at touching may disagree.
                let depth = a.or(b).unwrap().overlap;
                assert!(depth < 1e-12, "one-sided contact of depth {depth}");
            }
        }
    }
}

#[test]
fn periodic_image_pairs_match_interior_pairs() {
    let alpha = 3.0;
    let lx = 12.0;
    let p = params(alpha, 1e3, 0.4, 0.1);
    let make = |x0: f64| {
        // Centres closer than b_i + b_j: the pair overlaps whatever the angles.
        let a = ellipse(x0, 3.0, 0.4, 0.9, alpha);
        let mut b = ellipse(x0 + 0.45, 3.2, 2.0, 0.8, alpha);
        b.x = (b.x).rem_euclid(lx);
        free_system(p.clone(), lx, &[a, b], Drive::None)
    };
    let mut inside = make(5.0);
    let mut across = make(11.5);
    let fi = inside.evaluated().contact_forces();
    let fa = across.evaluated().contact_forces();
    assert!(fi[0].x.abs() > 1e-3, "the pair must be in contact");
    for k in 0..2 {
        assert!((fi[k].x - fa[k].x).abs() < 1e-9 && (fi[k].y - fa[k].y).abs() < 1e-9);
        assert!((fi[k].theta - fa[k].theta).abs() < 1e-9);
    }
    // Newton's third law for the pair.
    assert!((fi[0].x + fi[1].x).abs() < 1e-12 && (fi[0].y + fi[1].y).abs() < 1e-12);
}

/// A disc pressed by F_n onto a fixed wall disc and pushed sideways by F_t, with an external
/// torque that balances the friction torque when the contact sticks. Returns the tangential
/// force, the Coulomb cap μ k_n δ, the slip velocity at the contact point after the transient
/// and the contact force on the disc.
fn disc_on_wall(friction: f64, tangential: f64) -> (f64, f64, f64, (f64, f64)) {
    let r = 0.5;
    let lx = 10.0;
    let mut p = params(1.0, 1e3, friction, 0.1);
    p.wall_drag_scale = 1e15;
    let one = |x: f64| WallRow { x: vec![x], a: vec![r], b: vec![r], theta: vec![0.0] };
    let walls = WallsSpec { bottom: one(5.0), top: one(5.0), gap: 50.0 };
    let disc = Particle { x: 5.0, y: 2.0 * r, theta: 0.0, a: r, b: r };
    let mut s = System::new(p, lx, &[disc], Some(walls), Drive::None).unwrap();
    let normal = 1.0;
    let kn = s.derived().normal_stiffness;
    let lever = r - 0.5 * normal / kn;
    s.set_external_force(Some(vec![Dof { x: tangential, y: -normal, theta: lever * tangential }]))
        .unwrap();
    let relax = 1.0 / (kn * s.derived().mobility_minor);
    while s.time() < 100.0 * relax {
        s.step().unwrap();
    }
    let c: Vec<_> = s.evaluated().contacts().collect();
    assert_eq!(c.len(), 1);
    let c = c[0];
    // Force on the disc from the wall, whichever index order the pair has.
    let sign = if c.i == 0 { 1.0 } else { -1.0 };
    let (fx, fy) = (sign * c.force.0, sign * c.force.1);
    let (nx, ny) = (sign * c.normal.0, sign * c.normal.1);
    let ft = -fx * ny + fy * nx;
    let cap = friction * kn * c.overlap;
    // Slip: velocity of the disc's material point at the contact, along t (the wall is at rest).
    let v = s.evaluated().velocities()[0];
    let q = s.positions()[0];
    let (lx_, ly_) = (c.point.0 - q.x, c.point.1 - q.y);
    let (vx, vy) = (v.x - v.theta * ly_, v.y + v.theta * lx_);
    let slip = -vx * ny + vy * nx;
    (ft, cap, slip, (fx, fy))
}

#[test]
fn friction_sticks_below_the_coulomb_cap() {
    let (ft, cap, slip, f) = disc_on_wall(0.4, 0.2);
    assert!(ft.abs() < cap, "|f_t| = {} must be below the cap {cap}", ft.abs());
    // The contact force balances the external load (0.2, −1) up to a slow roll.
    assert!((f.0 + 0.2).abs() < 1e-3 && (f.1 - 1.0).abs() < 1e-6, "contact force {f:?}");
    assert!(ft.abs() > 0.19, "the spring carries the tangential load: {ft}");
    assert!(slip.abs() < 1e-6, "a sticking contact does not slip: v_t = {slip}");
}

#[test]
fn friction_slides_at_the_coulomb_cap() {
    let (ft, cap, slip, _) = disc_on_wall(0.4, 0.6);
    assert!((ft.abs() - cap).abs() < 1e-12 * cap, "|f_t| = {} must equal the cap {cap}", ft.abs());
    // The normal load is F_n = 1 up to the tilt of the normal as the disc slides over the wall.
    assert!((cap - 0.4).abs() < 0.03, "cap {cap}");
    assert!(slip.abs() > 1e-3, "a sliding contact slips: v_t = {slip}");
}

#[test]
fn frictionless_contacts_have_no_tangential_force() {
    let (ft, cap, slip, _) = disc_on_wall(0.0, 0.2);
    assert_eq!(cap, 0.0);
    assert!(ft.abs() < 1e-12);
    assert!(slip.abs() > 1e-3);
}

/// An ellipse lying flat (major axis along x) pressed by F_n onto a fixed flat wall ellipse and
/// pushed along x by F_t, with an external torque that balances the friction torque when the
/// contact sticks: the ellipse version of [`disc_on_wall`]. Returns (f_t, cap, slip, force).
fn ellipse_on_wall(friction: f64, tangential: f64) -> (f64, f64, f64, (f64, f64)) {
    let (a, b) = (0.75, 0.25);
    let lx = 10.0;
    let mut p = params(3.0, 1e3, friction, 0.1);
    p.wall_drag_scale = 1e15;
    let one = |x: f64| WallRow { x: vec![x], a: vec![a], b: vec![b], theta: vec![0.0] };
    let walls = WallsSpec { bottom: one(5.0), top: one(5.0), gap: 50.0 };
    let flat = Particle { x: 5.0, y: 2.0 * b, theta: 0.0, a, b };
    let mut s = System::new(p, lx, &[flat], Some(walls), Drive::None).unwrap();
    let normal = 1.0;
    let kn = s.derived().normal_stiffness;
    let lever = b - 0.5 * normal / kn;
    s.set_external_force(Some(vec![Dof { x: tangential, y: -normal, theta: lever * tangential }]))
        .unwrap();
    let relax = 1.0 / (kn * s.derived().mobility_minor);
    while s.time() < 100.0 * relax {
        s.step().unwrap();
    }
    let c: Vec<_> = s.evaluated().contacts().collect();
    assert_eq!(c.len(), 1);
    let c = c[0];
    let sign = if c.i == 0 { 1.0 } else { -1.0 };
    let (fx, fy) = (sign * c.force.0, sign * c.force.1);
    let (nx, ny) = (sign * c.normal.0, sign * c.normal.1);
    let ft = -fx * ny + fy * nx;
    let cap = friction * kn * c.overlap;
    let v = s.evaluated().velocities()[0];
    let q = s.positions()[0];
    let (px, py) = (c.point.0 - q.x, c.point.1 - q.y);
    let (vx, vy) = (v.x - v.theta * py, v.y + v.theta * px);
    (ft, cap, -vx * ny + vy * nx, (fx, fy))
}

#[test]
fn friction_between_ellipses_sticks_below_the_cap_and_slides_at_it() {
    let (ft, cap, slip, f) = ellipse_on_wall(0.4, 0.2);
    assert!(ft.abs() < cap && ft.abs() > 0.19, "sticking: |f_t| = {} (cap {cap})", ft.abs());
    assert!((f.0 + 0.2).abs() < 1e-3 && (f.1 - 1.0).abs() < 1e-6, "contact force {f:?}");
    assert!(slip.abs() < 1e-6, "a sticking contact does not slip: v_t = {slip}");
    let (ft, cap, slip, _) = ellipse_on_wall(0.4, 0.6);
    assert!((ft.abs() - cap).abs() < 1e-12 * cap, "sliding: |f_t| = {} vs cap {cap}", ft.abs());
    assert!((cap - 0.4).abs() < 0.03, "cap {cap}");
    assert!(slip.abs() > 1e-3, "a sliding contact slips: v_t = {slip}");
    let (ft, cap, _, _) = ellipse_on_wall(0.0, 0.2);
    assert!(cap == 0.0 && ft.abs() < 1e-12);
}

/// The tangential spring is a scalar along t = n rotated by +90°, so it turns with the pair if
/// its rate v_t vanishes for any rigid motion of the two bodies: a common translation plus a
/// rotation ω about any point moves both material points at the contact alike. A relative
/// slide gives v_t exactly. Dropping the ω × lever terms of v_t fails this.
#[test]
fn spring_rate_vanishes_for_rigid_motion_of_the_pair() {
    use arrest::core::contact_law::{PairContact, slip_rate};
    let mut rng = Rng::new(9);
    for _ in 0..200 {
        let ei = Ellipse::new(0.0, 0.0, 1.0, 1.0 / 3.0, rng.range(0.0, 6.3));
        let phi = rng.range(0.0, 6.3);
        let ej0 = Ellipse::new(0.0, 0.0, 0.8, 0.8 / 3.0, rng.range(0.0, 6.3));
        // Overlapping placement along a random direction.
        let mut dist = 2.0;
        let g = loop {
            let (rx, ry) = (dist * phi.cos(), dist * phi.sin());
            let ej = Ellipse { x: rx, y: ry, ..ej0 };
            if let (_, Some(g)) = contact_ellipses(&ei, &ej, rx, ry, PairWarmStart::COLD)
                && g.overlap > 1e-3
            {
                break (g, rx, ry);
            }
            dist -= 0.01;
        };
        let (g, rx, ry) = g;
        let c = PairContact {
            rx,
            ry,
            overlap: g.overlap,
            nx: g.nx,
            ny: g.ny,
            cx: g.cx,
            cy: g.cy,
            spring: 0.0,
        };
        // Rigid motion: velocity U + ω ẑ × (r − O) at the centres, spin ω.
        let (ux, uy, w) = (rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-2.0, 2.0));
        let (ox, oy) = (rng.range(-3.0, 3.0), rng.range(-3.0, 3.0));
        let at = |x: f64, y: f64| Dof { x: ux - w * (y - oy), y: uy + w * (x - ox), theta: w };
        let vt = slip_rate(&c, &at(0.0, 0.0), &at(rx, ry));
        assert!(vt.abs() < 1e-12, "rigid motion gives v_t = {vt}");
        // j slides by s along t = (−n_y, n_x) without spinning: v_t = s.
        let slide = rng.range(-1.0, 1.0);
        let vj = Dof { x: -slide * g.ny, y: slide * g.nx, theta: 0.0 };
        let vi = Dof { x: 0.0, y: 0.0, theta: 0.0 };
        assert!((slip_rate(&c, &vi, &vj) - slide).abs() < 1e-12);
        // i spinning alone about its centre moves its contact point by ω ẑ × (c − r_i).
        let vi = Dof { x: 0.0, y: 0.0, theta: w };
        let (mx, my) = (-w * g.cy, w * g.cx);
        let expect = -(mx * -g.ny + my * g.nx);
        assert!((slip_rate(&c, &vi, &Dof { x: 0.0, y: 0.0, theta: 0.0 }) - expect).abs() < 1e-12);
        // The overlap rate: zero for rigid motion, +s when j moves along n (towards i), and the
        // age of a new contact δn/δ̇n, capped at the step.
        use arrest::core::contact_law::{approach_rate, contact_age};
        assert!(approach_rate(&c, &at(0.0, 0.0), &at(rx, ry)).abs() < 1e-12);
        let vj = Dof { x: slide * g.nx, y: slide * g.ny, theta: 0.0 };
        let rest = Dof { x: 0.0, y: 0.0, theta: 0.0 };
        assert!((approach_rate(&c, &rest, &vj) - slide).abs() < 1e-12);
        assert_eq!(contact_age(1e-3, 0.5, 1.0), 2e-3);
        assert_eq!(contact_age(1e-3, 1e-4, 1.0), 1.0);
        assert_eq!(contact_age(1e-3, -1.0, 1.0), 0.5);
    }
}
