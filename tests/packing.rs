//! MODEL.md check 6 on prepared packings: σ_yy(bulk) ≈ P at rest and in steady shear, and in
//! steady shear the bulk shear stress τ = −σ_xy equals the wall forces per length,
//! τ ≈ −F_x(top wall)/L_x = F_x(bottom wall)/L_x.

mod common;
use arrest::core::Drive;
use arrest::measure::instant::{MeasureSet, Window, sample};
use common::*;

#[test]
fn settled_packing_carries_the_imposed_pressure() {
    let mut s = prepared_packing(150, 3.0, 0.4, 1e3, 3);
    let w = Window::new(&s, 3.0);
    let m = sample(&mut s, &w, MeasureSet::ALL);
    assert!((m.stress.yy - 1.0).abs() < 0.05, "σ_yy = {} (P = 1)", m.stress.yy);
    assert!(m.stress.xy.abs() < 0.05, "σ_xy = {} at rest", m.stress.xy);
    assert!(
        m.packing_fraction > 0.6 && m.contact_number > 2.5,
        "φ = {}, Z = {}",
        m.packing_fraction,
        m.contact_number
    );
    // At rest the top wall is held by the packing: Σ F_y(top) = P L_x.
    let (_, top) = s.wall_forces();
    assert!(
        (top.1 - s.lx()).abs() < 1e-3 * s.lx(),
        "top wall force {} vs P L_x = {}",
        top.1,
        s.lx()
    );
}

/// y-force that the particles below the line y = c exert on those above it, per length: the
/// mechanical normal stress across the line, independent of the virial formula.
fn force_across_line(s: &mut arrest::core::System, c: f64) -> (f64, f64) {
    let y: Vec<f64> = s.positions().iter().map(|q| q.y).collect();
    let lx = s.lx();
    let (mut fx, mut fy) = (0.0, 0.0);
    for k in s.contacts() {
        if (y[k.i] - c) * (y[k.j] - c) < 0.0 {
            let sign = if y[k.i] > y[k.j] { 1.0 } else { -1.0 };
            fx += sign * k.force.0;
            fy += sign * k.force.1;
        }
    }
    (fx / lx, fy / lx)
}

#[test]
fn steady_shear_stress_balances_the_wall_forces() {
    // Soft and small so that it runs in seconds; sheared long enough that the dilation that
    // follows the start of shear (drag-limited, strain ~ 5 here) is over.
    let mut s = prepared_packing(100, 3.0, 0.4, 300.0, 4);
    s.set_drive(Drive::Steady { viscous_number: 0.1 }).unwrap();
    while s.accumulated_strain() < 8.0 {
        s.step().unwrap();
    }
    let (mut tau, mut syy, mut line_y, mut top, mut bottom, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let every = (0.01 / (0.1 * s.derived().dt)).round() as u64;
    let mut k = 0u64;
    while s.accumulated_strain() < 20.0 {
        if k.is_multiple_of(every) {
            let w = Window::new(&s, 3.0);
            let m = sample(&mut s, &w, MeasureSet::ALL);
            tau += m.stress.shear();
            syy += m.stress.yy;
            let h = s.wall_gap().unwrap();
            line_y += force_across_line(&mut s, 0.5 * h).1;
            let (b, t) = s.wall_forces();
            top += -t.0 / s.lx();
            bottom += b.0 / s.lx();
            n += 1.0;
        }
        s.step().unwrap();
        k += 1;
    }
    let (tau, syy, line_y, top, bottom) = (tau / n, syy / n, line_y / n, top / n, bottom / n);
    assert!((syy - 1.0).abs() < 0.08, "virial σ_yy = {syy} (P = 1)");
    assert!((line_y - 1.0).abs() < 0.08, "force across the mid line = {line_y} (P = 1)");
    assert!(tau > 0.3, "a sheared packing resists: τ = {tau}");
    let wall = 0.5 * (top + bottom);
    assert!(
        (top - bottom).abs() < 0.25 * wall,
        "wall forces per length: top {top}, bottom {bottom}"
    );
    assert!((tau - wall).abs() < 0.25 * wall, "bulk τ = {tau} vs walls {wall}");
}
