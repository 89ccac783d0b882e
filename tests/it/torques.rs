//! Torques of the contact law (docs/MODEL.md, "Forces and torques"): angular-momentum balance of a
//! pair, the sense of rotation of an off-centre push, and the normal force's lever arm, which is
//! what turns frictionless ellipses.

use crate::common::*;
use arrest::core::rng::Rng;
use arrest::core::{Dof, Drive, System};

/// Two overlapping ellipses at random poses; returns the system (already evaluated).
fn random_pair(rng: &mut Rng, friction: f64) -> Option<System> {
    let a0 = 0.5 + rng.uniform();
    let a1 = 0.5 + rng.uniform();
    let alpha = 3.0;
    let t0 = std::f64::consts::TAU * rng.uniform();
    let t1 = std::f64::consts::TAU * rng.uniform();
    let dir = std::f64::consts::TAU * rng.uniform();
    // A centre distance that makes them overlap slightly for most draws.
    let dist = (a0 + a1) * (0.35 + 0.4 * rng.uniform());
    let p0 = ellipse(10.0, 10.0, t0, a0, alpha);
    let p1 = ellipse(10.0 + dist * dir.cos(), 10.0 + dist * dir.sin(), t1, a1, alpha);
    let mut s = free_system(params(alpha, 1e3, friction, 0.05), 40.0, &[p0, p1], Drive::None);
    let n_contacts = s.evaluated().contacts().count();
    (n_contacts == 1).then_some(s)
}

/// τ_i + τ_j + (r_i − r_j) × f_ij = 0 for the contact torques of a pair: the contact force is a
/// single force at one point, so the pair carries no net angular momentum. Checked on random
/// ellipse pairs, frictionless and (after some sliding, so that springs are loaded) frictional.
#[test]
fn pair_torques_balance_the_moment_of_the_contact_force() {
    let mut rng = Rng::new(11);
    let mut checked = 0;
    for trial in 0..400 {
        let friction = if trial % 2 == 0 { 0.0 } else { 0.4 };
        let Some(mut s) = random_pair(&mut rng, friction) else { continue };
        if friction > 0.0 {
            // Opposite tangential pushes load the spring.
            s.set_external_force(Some(vec![
                Dof { x: 0.3, y: -0.2, theta: 0.05 },
                Dof { x: -0.3, y: 0.2, theta: -0.02 },
            ]))
            .unwrap();
            for _ in 0..20 {
                if s.step().is_err() {
                    break;
                }
            }
        }
        let contacts: Vec<_> = s.evaluated().contacts().collect();
        if contacts.len() != 1 {
            continue;
        }
        let c = contacts[0];
        let f = s.evaluated().contact_forces();
        // r_j − r_i through the image is c.r; the moment of f (on i) about r_j: (r_i − r_j) × f.
        let (rx, ry) = (-c.r.0, -c.r.1);
        let moment = rx * c.force.1 - ry * c.force.0;
        let total = f[c.i].theta + f[c.j].theta + moment;
        let scale = c.force.0.hypot(c.force.1) * (c.r.0.hypot(c.r.1)).max(1.0);
        assert!(
            total.abs() < 1e-10 * scale,
            "trial {trial}: τ_i + τ_j + (r_i − r_j) × f = {total:e} (scale {scale:e})"
        );
        // Newton's third law for the summed forces too.
        assert!((f[c.i].x + f[c.j].x).abs() < 1e-12 * scale);
        assert!((f[c.i].y + f[c.j].y).abs() < 1e-12 * scale);
        checked += 1;
    }
    assert!(checked > 100, "only {checked} pairs in contact");
}

/// A frictionless ellipse pressed from above, right of its centre, by a small ellipse lying
/// along x turns clockwise: the force on it is along minus its outward normal at the contact,
/// n ∝ (x/a², y/b²), so τ = (c − r) × f = −|f| (x n_y − y n_x)/|n| < 0 for x > 0 on the upper
/// side. The torque equals (c − r) × f exactly, and θ decreases when the system steps.
#[test]
fn an_off_centre_push_turns_a_frictionless_ellipse_the_right_way() {
    let alpha: f64 = 3.0;
    let a: f64 = 1.0;
    let b = a / alpha;
    let x_off = 0.5 * a;
    let y_top = b * (1.0 - (x_off / a).powi(2)).sqrt();
    let small = 0.3;
    let e = ellipse(10.0, 10.0, 0.0, a, alpha);
    let pusher = ellipse(10.0 + x_off, 10.0 + y_top + small / alpha - 2e-3, 0.0, small, alpha);
    let mut s = free_system(params(alpha, 1e3, 0.0, 0.05), 40.0, &[e, pusher], Drive::None);
    let f = s.evaluated().contact_forces();
    let c: Vec<_> = s.evaluated().contacts().collect();
    assert_eq!(c.len(), 1);
    let c = c[0];
    // Force on the big ellipse (particle 0) points downwards.
    let (fx, fy) = if c.i == 0 { c.force } else { (-c.force.0, -c.force.1) };
    assert!(fy < 0.0, "force on the ellipse {fx}, {fy}");
    let tau = f[0].theta;
    assert!(tau < 0.0, "torque on the ellipse {tau} must be clockwise");
    let lever = (c.point.0 - 10.0, c.point.1 - 10.0);
    let expect = lever.0 * fy - lever.1 * fx;
    assert!((tau - expect).abs() < 1e-9 * expect.abs(), "τ {tau} vs (c − r) × f {expect}");
    for _ in 0..50 {
        s.step().unwrap();
    }
    assert!(s.positions()[0].theta < -1e-6, "θ = {}", s.positions()[0].theta);
}

/// The torque of the normal force is what turns a frictionless ellipse: on random frictionless
/// contacts the force is along the normal (no tangential part), and yet many contacts carry a
/// torque above 0.1 a_i |f|. A law that dropped the normal force's torque would give zero here.
#[test]
fn the_normal_force_has_a_lever_arm_on_an_ellipse() {
    let mut rng = Rng::new(5);
    let mut seen = 0;
    for _ in 0..200 {
        let Some(mut s) = random_pair(&mut rng, 0.0) else { continue };
        let c: Vec<_> = s.evaluated().contacts().collect();
        let c = c[0];
        let f = s.evaluated().contact_forces();
        let a_i = s.major_semi_axes()[c.i];
        let fmag = c.force.0.hypot(c.force.1);
        // Frictionless: the force is along the normal.
        let cross = c.force.0 * c.normal.1 - c.force.1 * c.normal.0;
        assert!(cross.abs() < 1e-12 * fmag);
        if f[c.i].theta.abs() > 0.1 * a_i * fmag {
            seen += 1;
        }
    }
    assert!(seen > 20, "only {seen} contacts with a normal-force torque above 0.1 a|f|");
}
