//! Measurements with known answers on hand-built configurations (issue 11, item 4): φ, Z, Z
//! without rattlers, S2, θ_{e·ŷ} and the contact stress on a hexagonal patch of discs and on
//! separated ellipses; and the fluid profile against the wall velocities.

use crate::common::*;
use arrest::core::{Drive, Particle, System, WallRow, WallsSpec};
use arrest::measure::instant::{
    Window, contact_number, orientation, packing_fraction, stress, window_particles,
};
use std::f64::consts::PI;

const R: f64 = 0.5;
/// Lattice spacing of the patch: 2 % closer than touching, δ = 2R − S.
const S: f64 = 0.98;

fn disc(x: f64, y: f64) -> Particle {
    Particle { x, y, theta: 0.0, a: R, b: R }
}

/// A site of the triangular lattice of spacing S around (10, 10).
fn site(i: f64, j: f64) -> (f64, f64) {
    (10.0 + S * (i + 0.5 * j), 10.0 + S * (0.75f64.sqrt() * j))
}

/// The patch: 0 a centre disc, 1–6 its ring (3 contacts each: the centre and two ring
/// neighbours), 7 a disc on the next shell touching ring discs 1 and 2 only, 8 a disc touching
/// only 7 (so 7 has 3 contacts until 8 is dropped as a rattler, then 2: dropped too), and 9 an
/// isolated disc.
fn patch() -> (System, Vec<(usize, usize)>) {
    let ring = [(1.0, 0.0), (0.0, 1.0), (-1.0, 1.0), (-1.0, 0.0), (0.0, -1.0), (1.0, -1.0)];
    let mut p = vec![disc(site(0.0, 0.0).0, site(0.0, 0.0).1)];
    for (i, j) in ring {
        let (x, y) = site(i, j);
        p.push(disc(x, y));
    }
    // Ring discs 1 = (1, 0) and 2 = (0, 1): the second-shell site next to both is (1, 1).
    let (x7, y7) = site(1.0, 1.0);
    p.push(disc(x7, y7));
    // 8 continues outward from the centre through 7, one spacing further.
    let (cx, cy) = site(0.0, 0.0);
    let (ux, uy) = ((x7 - cx) / 3f64.sqrt() / S, (y7 - cy) / 3f64.sqrt() / S);
    p.push(disc(x7 + S * ux, y7 + S * uy));
    p.push(disc(2.0, 2.0));
    let mut edges: Vec<(usize, usize)> = (1..=6).map(|k| (0, k)).collect();
    edges.extend((1..=6).map(|k| (k.min(k % 6 + 1), k.max(k % 6 + 1))));
    edges.extend([(1, 7), (2, 7), (7, 8)]);
    let s = free_system(params(1.0, 1e3, 0.0, 0.1), 30.0, &p, Drive::None);
    (s, edges)
}

#[test]
fn hexagonal_patch_has_the_contacts_it_was_built_with() {
    let (mut s, edges) = patch();
    let mut found: Vec<(usize, usize)> =
        s.evaluated().contacts().map(|c| (c.i.min(c.j), c.i.max(c.j))).collect();
    found.sort();
    let mut expected = edges.clone();
    expected.sort();
    assert_eq!(found, expected, "the patch's contact list");
    for c in s.evaluated().contacts() {
        assert!((c.overlap - (2.0 * R - S)).abs() < 1e-9, "overlap {}", c.overlap);
    }
}

#[test]
fn contact_number_with_and_without_rattlers() {
    let (mut s, edges) = patch();
    let all: Vec<usize> = (0..10).collect();
    let (z, z_nr) = contact_number(s.evaluated(), &all);
    // Z = 2 N_c / N over all ten discs.
    assert!((z - 2.0 * edges.len() as f64 / 10.0).abs() < 1e-12, "Z = {z}");
    // Rattlers: 9 (none), 8 (one), then 7 (three, two once 8 is gone). Left: the centre with 6
    // and the ring with 3 each.
    assert!((z_nr - (6.0 + 6.0 * 3.0) / 7.0).abs() < 1e-12, "Z without rattlers = {z_nr}");
    // Over a subset: the centre alone has 6.
    let (z0, _) = contact_number(s.evaluated(), &[0]);
    assert_eq!(z0, 6.0);
}

#[test]
fn packing_fraction_counts_centres_inside_the_window() {
    let (s, _) = patch();
    // A band holding the centre row (y = 10) but not the rows above and below (y = 10 ± 0.85)
    // nor disc 9 (y = 2).
    let window = Window { y_lo: 9.5, y_hi: 10.5, width: s.lx() };
    let inside = window_particles(&s, &window);
    assert_eq!(inside, vec![0, 1, 4]);
    let phi = packing_fraction(&s, &window, &inside);
    let expect = 3.0 * PI * R * R / (1.0 * 30.0);
    assert!((phi - expect).abs() < 1e-14, "φ = {phi}, expected {expect}");
}

#[test]
fn contact_stress_of_the_patch_is_the_lattice_sum() {
    let (mut s, edges) = patch();
    let window = Window { y_lo: 0.0, y_hi: 20.0, width: s.lx() };
    let st = stress(s.evaluated(), &window);
    // Every contact: f = k_n δ n along the centre line, r = r_i − r_j of length S, so
    // f^k r^l = k_n δ S n^k n^l; sum the lattice directions by hand.
    let kn = s.derived().normal_stiffness;
    let q = s.positions();
    let (mut xx, mut xy, mut yy) = (0.0, 0.0, 0.0);
    for &(i, j) in &edges {
        let (dx, dy) = (q[i].x - q[j].x, q[i].y - q[j].y);
        let d = (dx * dx + dy * dy).sqrt();
        let f = kn * (2.0 * R - d);
        xx += f * dx * dx / d;
        xy += f * dx * dy / d;
        yy += f * dy * dy / d;
    }
    let area = window.area();
    for (got, want, name) in [
        (st.xx, xx / area, "xx"),
        (st.xy, xy / area, "xy"),
        (st.yx, xy / area, "yx"),
        (st.yy, yy / area, "yy"),
    ] {
        assert!(
            (got - want).abs() < 1e-9 * want.abs().max(1.0),
            "σ_{name} = {got}, expected {want}"
        );
    }
    // Discs carry no contact torque: the stress is symmetric. The patch is nearly isotropic
    // (only 7–8 break the hexagonal symmetry), all contacts compressive.
    assert!((st.xy - st.yx).abs() < 1e-12);
    assert!(st.xx > 0.0 && st.yy > 0.0);
}

#[test]
fn nematic_order_and_mean_angle_of_set_orientations() {
    // Four separated ellipses: two at 30° from +x, two at 60°. Folded to e_y ≥ 0, their angles
    // from +ŷ (positive towards +x) are 60° and 30°, mean 45°; S2 = |⟨e^{2iθ}⟩| = cos 30°.
    let deg = PI / 180.0;
    let p: Vec<Particle> = [30.0, 60.0, 30.0 + 180.0, 60.0 - 360.0]
        .iter()
        .enumerate()
        .map(|(k, &a)| ellipse(3.0 + 4.0 * k as f64, 5.0, a * deg, 1.0, 3.0))
        .collect();
    let s = free_system(params(3.0, 1e3, 0.0, 0.1), 30.0, &p, Drive::None);
    let (s2, angle) = orientation(&s, &[0, 1, 2, 3]);
    assert!((s2 - (30.0 * deg).cos()).abs() < 1e-12, "S2 = {s2}");
    assert!((angle - 45.0).abs() < 1e-10, "θ = {angle}");
    // Mirror images (−30°, −60°): θ = −45°, S2 unchanged; all aligned: S2 = 1.
    let m: Vec<Particle> = p.iter().map(|q| Particle { theta: -q.theta, ..*q }).collect();
    let s = free_system(params(3.0, 1e3, 0.0, 0.1), 30.0, &m, Drive::None);
    let (s2m, anglem) = orientation(&s, &[0, 1, 2, 3]);
    assert!((s2m - s2).abs() < 1e-12 && (anglem + 45.0).abs() < 1e-10, "{s2m} {anglem}");
    let (s2_one, _) = orientation(&s, &[0, 2]);
    assert!((s2_one - 1.0).abs() < 1e-12);
    // Two perpendicular ellipses have no order.
    let (s2_none, _) = orientation(
        &free_system(
            params(3.0, 1e3, 0.0, 0.1),
            30.0,
            &[ellipse(3.0, 5.0, 0.0, 1.0, 3.0), ellipse(9.0, 5.0, 90.0 * deg, 1.0, 3.0)],
            Drive::None,
        ),
        &[0, 1],
    );
    assert!(s2_none < 1e-12);
}

/// Gap h of [`free_cell`].
const CELL_GAP: f64 = 10.0;

/// Two contact-free ellipses (particles 0, 1) between rows of 12 wall particles (2–13 the bottom
/// row, 14–25 the top), L_x = 12, gap [`CELL_GAP`].
fn free_cell(p: arrest::core::ModelParams, drive: Drive) -> System {
    let lx = 12.0;
    let row = |n: usize| WallRow {
        x: (0..n).map(|k| (k as f64 + 0.5) * lx / n as f64).collect(),
        a: vec![0.45; n],
        b: vec![0.15; n],
        theta: vec![0.0; n],
    };
    let walls = WallsSpec { bottom: row(12), top: row(12), gap: CELL_GAP };
    let free = [ellipse(3.0, 3.0, 0.3, 0.6, 3.0), ellipse(8.0, 7.5, -0.4, 0.6, 3.0)];
    let mut s = System::new(p, lx, &free, Some(walls), drive).unwrap();
    assert_eq!(s.evaluated().contacts().count(), 0, "the free ellipses touch nothing");
    s
}

#[test]
fn fluid_profile_meets_the_walls_at_the_wall_lines() {
    // Two contact-free ellipses between walls in steady shear move with the fluid: their
    // velocities extrapolate to the wall particles' velocities at y = 0 and y = h.
    let h = CELL_GAP;
    let j = 0.1;
    let mut s = free_cell(params(3.0, 1e3, 0.0, 0.1), Drive::Steady { viscous_number: j });
    let gamma_dot = s.shear_rate();
    assert!(gamma_dot > 0.0);
    let q: Vec<(f64, f64)> = s.positions()[..2].iter().map(|p| (p.x, p.y)).collect();
    let v = s.evaluated().velocities().to_vec();
    let slope = (v[1].x - v[0].x) / (q[1].1 - q[0].1);
    assert!((slope - gamma_dot).abs() < 1e-12 * gamma_dot, "bulk rate {slope} vs γ̇ {gamma_dot}");
    let at = |y: f64| v[0].x + slope * (y - q[0].1);
    let bottom = v[2].x;
    let top = v[2 + 12].x;
    assert!(v[2..14].iter().all(|w| w.x == bottom && w.y == 0.0));
    assert!(v[14..26].iter().all(|w| w.x == top));
    assert!((at(0.0) - bottom).abs() < 1e-12, "u_f(0) = {} vs wall {bottom}", at(0.0));
    assert!((at(h) - top).abs() < 1e-12, "u_f(h) = {} vs wall {top}", at(h));
    assert!((top - bottom - gamma_dot * h).abs() < 1e-12);
    // Free ellipses spin with the fluid's vorticity: overdamped torque balance under ω_f = −γ̇/2
    // and the orientation-dependent drive, never faster than γ̇.
    assert!(v[0].theta < 0.0 && v[0].theta.abs() < gamma_dot);
}

#[test]
fn a_fluid_dilating_with_the_cell_carries_free_particles_with_the_walls() {
    // The same cell without shear: the top wall, touching nothing, falls under the pressure at
    // ẏ_w = −P L_x/ζ_w. The model's fluid has no y-velocity, so contact-free ellipses stay put;
    // a fluid dilating with the cell (model.fluid_dilation = "affine") carries them at
    // u_y = (ẏ_w/h) y, which is ẏ_w at the top wall line and 0 at the bottom one.
    use arrest::core::params::FluidDilation;
    let h = CELL_GAP;
    let velocities = |dilation: FluidDilation| {
        let p =
            arrest::core::ModelParams { fluid_dilation: dilation, ..params(3.0, 1e3, 0.0, 0.1) };
        let mut s = free_cell(p, Drive::None);
        let y: Vec<f64> = s.positions()[..2].iter().map(|p| p.y).collect();
        (y, s.evaluated().velocities().to_vec())
    };
    let (_, still) = velocities(FluidDilation::None);
    let top_vy = still[14].y;
    assert!(top_vy < 0.0, "the top wall falls under the pressure: {top_vy}");
    assert!(still[..2].iter().all(|v| v.x == 0.0 && v.y == 0.0), "{still:?}");
    let (y, carried) = velocities(FluidDilation::Affine);
    assert_eq!(carried[14].y, top_vy, "the wall's own law is unchanged");
    assert!(carried[2..14].iter().all(|w| w.y == 0.0));
    for k in 0..2 {
        let expected = top_vy * y[k] / h;
        assert!((carried[k].y - expected).abs() < 1e-12 * top_vy.abs(), "{k}: {carried:?}");
        assert_eq!(carried[k].x, 0.0);
    }
}
