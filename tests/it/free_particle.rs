//! docs/MODEL.md checks 1 and 2: a free ellipse in shear follows Jeffery's orbit, and a dragged
//! ellipse moves with the Chwang–Wu mobilities.

use crate::common::*;
use arrest::core::params::{DragLaw, FluidRotation};
use arrest::core::{Dof, Drive, ModelParams};
use std::f64::consts::{PI, TAU};

/// Jeffery's orbit as a function of the imposed strain γ: tan θ = −α⁻¹ tan(α γ/(α²+1)), on the
/// continuous branch from θ(0) = 0.
fn jeffery_angle(alpha: f64, strain: f64) -> f64 {
    let phi = alpha * strain / (alpha * alpha + 1.0);
    let k = (phi / PI).round();
    -((phi - k * PI).tan() / alpha).atan() - k * PI
}

#[test]
fn free_ellipse_follows_jeffery_orbit_and_period() {
    let alpha = 3.0;
    let p = params(alpha, 255.0, 0.0, 0.1);
    let rate = 1.0;
    let mut s = free_system(
        p,
        20.0,
        &[ellipse(5.0, 0.0, 0.0, 0.8, alpha)],
        Drive::Steady { viscous_number: rate },
    );
    let period = TAU * (alpha + 1.0 / alpha) / rate;
    let mut max_err: f64 = 0.0;
    let mut prev = (0.0, 0.0);
    let mut crossing = None;
    // θ is wrapped into [−π, π] at pair-list rebuilds (which the turn of the ellipse's tips
    // triggers): follow the unwrapped angle.
    let mut theta = 0.0;
    let mut last = s.positions()[0].theta;
    while s.time() < 1.05 * period {
        s.step().unwrap();
        let now = s.positions()[0].theta;
        theta += (now - last) - TAU * ((now - last) / TAU).round();
        last = now;
        let t = s.time();
        max_err = max_err.max((theta - jeffery_angle(alpha, rate * t)).abs());
        if crossing.is_none() && theta <= -TAU {
            // Linear interpolation of the time at which θ = −2π.
            let (t0, th0) = prev;
            crossing = Some(t0 + (t - t0) * (-TAU - th0) / (theta - th0));
        }
        prev = (t, theta);
    }
    assert!(max_err < 1e-5, "angle error {max_err}");
    let measured = crossing.expect("a full turn");
    let rel = (measured - period).abs() / period;
    assert!(rel < 1e-4, "period {measured} vs {period}: relative error {rel}");
    // The centre is advected by the fluid at y − y_mid = 0: it stays put.
    assert!((s.positions()[0].y).abs() < 1e-15);
}

#[test]
fn oscillatory_shear_returns_the_ellipse_every_period() {
    let alpha = 3.0;
    let p = params(alpha, 255.0, 0.0, 0.1);
    let drive = Drive::Oscillatory { strain_amplitude: 2.0, viscous_number: 0.5 };
    let period = drive.period().unwrap();
    let mut s = free_system(p, 20.0, &[ellipse(5.0, 0.0, 0.0, 0.8, alpha)], drive);
    let mut max_err: f64 = 0.0;
    let mut at_period = f64::NAN;
    while s.time() < period {
        s.step().unwrap();
        let theta = s.positions()[0].theta;
        max_err = max_err.max((theta - jeffery_angle(alpha, s.strain())).abs());
        at_period = theta;
    }
    assert!(max_err < 1e-5, "angle error {max_err}");
    // Back to (nearly) θ = 0 after one period (the last step overshoots T by < δt).
    let overshoot = s.time() - period;
    assert!(overshoot < s.derived().dt);
    let omega_at_start = -(1.0 / (alpha * alpha + 1.0)) * drive.shear_rate_amplitude();
    assert!((at_period - omega_at_start * overshoot).abs() < 1e-5, "θ(T) = {at_period}");
}

#[test]
fn dragged_ellipse_moves_with_chwang_wu_mobility() {
    let alpha = 3.0;
    let theta: f64 = 0.3;
    let p = params(alpha, 1e3, 0.0, 0.1);
    let mut s = free_system(p, 20.0, &[ellipse(5.0, 1.0, theta, 0.8, alpha)], Drive::None);
    let drag = s.derived().drag;
    let (e_x, e_y) = (theta.cos(), theta.sin());
    let force = 0.7;
    // Along the major axis.
    s.set_external_force(Some(vec![Dof { x: force * e_x, y: force * e_y, theta: 0.0 }])).unwrap();
    let v = s.evaluated().velocities()[0];
    let expect = force / (3.0 * PI * drag.c_fa);
    assert!((v.x - expect * e_x).abs() < 1e-14 && (v.y - expect * e_y).abs() < 1e-14);
    // Along the minor axis.
    s.set_external_force(Some(vec![Dof { x: -force * e_y, y: force * e_x, theta: 0.0 }])).unwrap();
    let v = s.evaluated().velocities()[0];
    let expect = force / (3.0 * PI * drag.c_fb);
    assert!((v.x + expect * e_y).abs() < 1e-14 && (v.y - expect * e_x).abs() < 1e-14);
    // A torque turns it at τ/(4π η_f a b c_Mr).
    s.set_external_force(Some(vec![Dof { x: 0.0, y: 0.0, theta: 0.2 }])).unwrap();
    let v = s.evaluated().velocities()[0];
    let expect = 0.2 / (4.0 * PI * 0.8 * (0.8 / alpha) * drag.c_mr);
    assert!((v.theta - expect).abs() < 1e-14);
    // Constant force along the major axis: Heun is exact for a uniform translation.
    s.set_external_force(Some(vec![Dof { x: force * e_x, y: force * e_y, theta: 0.0 }])).unwrap();
    let start = s.positions()[0];
    s.run(1000).unwrap();
    let end = s.positions()[0];
    let dist = ((end.x - start.x).powi(2) + (end.y - start.y).powi(2)).sqrt();
    let expect = force / (3.0 * PI * drag.c_fa) * s.time();
    assert!((dist - expect).abs() < 1e-10 * expect, "{dist} {expect}");
}

#[test]
fn the_chwang_wu_drag_laws_scale_force_by_2a_and_torque_by_2b_over_their_length_unit() {
    // `model.drag = "chwang-wu"`: F = 6π η_f a c Δu and T = 8π η_f a b² c Δω with lengths in
    // units of R̄ = d̄/2, i.e. the printed mobilities divided by 2a/R̄ = 4a and 2b/R̄ = 4b;
    // `"chwang-wu-minor-axis"`: the same in units of the mean minor semi-axis b̄ = R̄/√α, i.e.
    // divided by 2a/b̄ and 2b/b̄. The fluid's advection and the Jeffery coupling are ratios and
    // do not change.
    let alpha: f64 = 3.0;
    let (a, theta): (f64, f64) = (0.8, 0.3);
    let b = a / alpha;
    for (law, unit) in [(DragLaw::ChwangWu, 0.5), (DragLaw::ChwangWuMinorAxis, 0.5 / alpha.sqrt())]
    {
        let p = ModelParams { drag_law: law, ..params(alpha, 1e3, 0.0, 0.1) };
        let mut s =
            free_system(p.clone(), 20.0, &[ellipse(5.0, 1.0, theta, a, alpha)], Drive::None);
        let drag = s.derived().drag;
        let (e_x, e_y) = (theta.cos(), theta.sin());
        let force = 0.7;
        s.set_external_force(Some(vec![Dof { x: force * e_x, y: force * e_y, theta: 0.0 }]))
            .unwrap();
        let v = s.evaluated().velocities()[0];
        // 6π η_f (a/unit) c_fa in the printed model's 2D units (η_f = 1).
        let expect = force / (6.0 * PI * drag.c_fa * (a / unit));
        assert!(
            (v.x - expect * e_x).abs() < 1e-14 && (v.y - expect * e_y).abs() < 1e-14,
            "{law:?}: {v:?}"
        );
        s.set_external_force(Some(vec![Dof { x: 0.0, y: 0.0, theta: 0.2 }])).unwrap();
        let v = s.evaluated().velocities()[0];
        // 8π η_f a b² c_Mr with a, b in the unit, times unit² for the 2D torque 4π η_f a b c_Mr.
        let expect = 0.2 / (8.0 * PI * (a / unit) * (b / unit).powi(2) * drag.c_mr) / (unit * unit);
        assert!((v.theta - expect).abs() < 1e-13 * expect, "{law:?}: {} {expect}", v.theta);
        // A free ellipse in shear still follows Jeffery's orbit (the coupling is a ratio).
        let drive = Drive::Steady { viscous_number: 0.1 };
        let mut s = free_system(p, 20.0, &[ellipse(5.0, 1.0, 0.0, a, alpha)], drive);
        let omega = s.evaluated().velocities()[0].theta;
        let jeffery = -(1.0 / (alpha * alpha + 1.0)) * 0.1;
        assert!((omega - jeffery).abs() < 1e-14, "{law:?}: {omega} {jeffery}");
    }
}

#[test]
fn the_as_printed_fluid_rotation_turns_a_free_ellipse_against_the_flow() {
    // `model.fluid_rotation = "as-printed"` takes the paper's ω_f = +γ̇/2 literally: a free
    // ellipse along the flow then turns counter-clockwise at +γ̇/(α² + 1), the mirror image of
    // Jeffery's −γ̇/(α² + 1), and across it at +γ̇ α²/(α² + 1); the translation is unchanged.
    let alpha = 3.0;
    let rate = 0.1;
    let drive = Drive::Steady { viscous_number: rate };
    for (theta, factor) in [(0.0, 1.0), (0.5 * PI, alpha * alpha)] {
        let mut omega = [0.0; 2];
        let mut ux = [0.0; 2];
        for (k, rotation) in
            [FluidRotation::Vorticity, FluidRotation::AsPrinted].into_iter().enumerate()
        {
            let p = ModelParams { fluid_rotation: rotation, ..params(alpha, 1e3, 0.0, 0.1) };
            let mut s = free_system(p, 20.0, &[ellipse(5.0, 1.0, theta, 0.8, alpha)], drive);
            let v = s.evaluated().velocities()[0];
            (omega[k], ux[k]) = (v.theta, v.x);
        }
        let jeffery = -factor / (alpha * alpha + 1.0) * rate;
        assert!((omega[0] - jeffery).abs() < 1e-14, "{omega:?} {jeffery}");
        assert!((omega[1] + jeffery).abs() < 1e-14, "{omega:?} {jeffery}");
        assert_eq!(ux[0], ux[1]);
    }
}

#[test]
fn a_spinning_disc_reports_its_current_orientation() {
    // A free disc in steady shear turns at ω = −γ̇/2. Its stored direction is not integrated (no
    // contact depends on it), so measurements and frames must read the direction from θ.
    let rate = 1.0;
    let mut s = free_system(
        params(1.0, 1e3, 0.0, 0.1),
        30.0,
        &[ellipse(15.0, 0.0, 0.3, 0.5, 1.0)],
        Drive::Steady { viscous_number: rate },
    );
    s.run(2000).unwrap();
    let theta = s.positions()[0].theta;
    assert!((theta - 0.3).abs() > 0.1, "the disc has turned: θ = {theta}");
    let (c, sn) = s.direction(0);
    assert!((c - theta.cos()).abs() < 1e-12 && (sn - theta.sin()).abs() < 1e-12);
    let (order, angle) = arrest::measure::instant::orientation(&s, &[0]);
    assert!((order - 1.0).abs() < 1e-12);
    let (mut ex, mut ey) = (theta.cos(), theta.sin());
    if ey < 0.0 {
        (ex, ey) = (-ex, -ey);
    }
    assert!((angle - ex.atan2(ey).to_degrees()).abs() < 1e-9, "θ_e·ŷ = {angle}");
}
