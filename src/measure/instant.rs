//! Instantaneous measurements over the measurement window (docs/MODEL.md, "Measurements"):
//!
//! - packing fraction φ = Σ π a_i b_i / A over particles whose centre lies in the window, A its area;
//! - contact number Z = mean number of contacts of the particles in the window (= 2N_c/N), and
//!   Z without rattlers: particles with fewer than 3 contacts are dropped iteratively;
//! - nematic order S2 = |⟨e^{2iθ}⟩| (the largest eigenvalue of Q = ⟨2eeᵀ − I⟩);
//! - mean angle θ_{e·ŷ}: each e folded to e_y ≥ 0, its angle from +ŷ in (−90°, 90°], positive
//!   towards +x, averaged, in degrees;
//! - stress σ^{kl} = (1/A) Σ_c f^k r^l over contacts whose contact point lies in the window, f the
//!   force on i from j and r = r_i − r_j; compression positive, σ_yy ≈ P at steady state.

use crate::core::geometry::broad_phase::Group;
use crate::core::orientation::orientation_order;
use crate::core::{Evaluated, System};
use std::f64::consts::PI;

/// The measurement window: a horizontal band y ∈ [y_lo, y_hi] over the periodic length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Window {
    /// Lower edge.
    pub y_lo: f64,
    /// Upper edge.
    pub y_hi: f64,
    /// Width (the periodic length L_x).
    pub width: f64,
}

impl Window {
    /// The band more than `exclusion` (in d̄) from both wall lines. If the gap is too small for
    /// that, the whole gap. Without walls, the band spanned by the particle centres.
    pub fn new(system: &System, exclusion: f64) -> Window {
        let width = system.lx();
        match system.wall_gap() {
            Some(h) if h > 2.0 * exclusion => {
                Window { y_lo: exclusion, y_hi: h - exclusion, width }
            }
            Some(h) => Window { y_lo: 0.0, y_hi: h, width },
            None => {
                let n = system.n_mobile();
                let ys = system.positions()[..n].iter().map(|p| p.y);
                let (lo, hi) = ys.fold((f64::MAX, f64::MIN), |(l, h), y| (l.min(y), h.max(y)));
                let (lo, hi) = if n == 0 { (0.0, 0.0) } else { (lo, hi) };
                Window { y_lo: lo, y_hi: hi, width }
            }
        }
    }

    /// Area A of the band.
    pub fn area(&self) -> f64 {
        (self.y_hi - self.y_lo) * self.width
    }

    /// Whether a height lies in the band.
    #[inline]
    pub fn contains(&self, y: f64) -> bool {
        y >= self.y_lo && y <= self.y_hi
    }
}

/// Which off-diagonal element of the contact stress is the paper's shear stress σ (in units of
/// P, positive with γ̇ in steady shear). The contact stress σ^{kl} = (1/A) Σ f^k r^l is not
/// symmetric for ellipses: σ_xy − σ_yx = Σ τ_contact / A, the density of the contact torques,
/// which balance the viscous torques of particles that turn slower than the fluid's vorticity
/// (measured 1.6 J for μp = 0 and 2.6 J for μp = 0.4 at J = 0.1; docs/MODEL-NOTES.md, "Which
/// shear stress").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShearStress {
    /// τ = −(σ_xy + σ_yx)/2, the symmetric (Cauchy) part: the default, the reading closest to
    /// the paper's steady-shear μ (docs/MODEL-NOTES.md).
    #[default]
    Symmetric,
    /// τ = −σ_xy = −Σ f_x r_y / A, the x-force across horizontal lines (docs/MODEL.md's reading).
    Xy,
    /// τ = −σ_yx = −Σ f_y r_x / A (the other index order of the virial).
    Yx,
}

impl ShearStress {
    /// The name used in presets.
    pub fn name(self) -> &'static str {
        match self {
            ShearStress::Symmetric => "symmetric",
            ShearStress::Xy => "xy",
            ShearStress::Yx => "yx",
        }
    }

    /// τ from the two off-diagonal elements σ_xy and σ_yx.
    pub fn of(self, xy: f64, yx: f64) -> f64 {
        match self {
            ShearStress::Symmetric => -0.5 * (xy + yx),
            ShearStress::Xy => -xy,
            ShearStress::Yx => -yx,
        }
    }
}

/// Which quantities to compute (a scene pays only for what it asks).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MeasureSet {
    /// φ.
    pub packing_fraction: bool,
    /// Z and Z without rattlers (needs the contact network).
    pub contact_number: bool,
    /// S2 and θ_{e·ŷ}.
    pub orientation: bool,
    /// σ (needs the contact forces).
    pub stress: bool,
    /// Which element of σ is the shear stress τ.
    pub shear_stress: ShearStress,
}

impl MeasureSet {
    /// Everything.
    pub const ALL: MeasureSet = MeasureSet {
        packing_fraction: true,
        contact_number: true,
        orientation: true,
        stress: true,
        shear_stress: ShearStress::Symmetric,
    };
}

/// The 2D stress tensor (in units of P), compression positive.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stress {
    /// σ_xx.
    pub xx: f64,
    /// σ_xy.
    pub xy: f64,
    /// σ_yx.
    pub yx: f64,
    /// σ_yy.
    pub yy: f64,
}

impl Stress {
    /// Pressure p = (σ_xx + σ_yy)/2.
    pub fn pressure(&self) -> f64 {
        0.5 * (self.xx + self.yy)
    }

    /// The shear stress the paper calls σ in the given reading (sign of γ̇ in steady shear).
    pub fn shear(&self, reading: ShearStress) -> f64 {
        reading.of(self.xy, self.yx)
    }
}

/// One sample of the instantaneous measurements. Quantities not asked for are NaN.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Step count.
    pub step: u64,
    /// Time t.
    pub time: f64,
    /// Imposed strain γ(t).
    pub strain: f64,
    /// Accumulated strain γ_acc.
    pub accumulated_strain: f64,
    /// Shear rate γ̇(t).
    pub shear_rate: f64,
    /// φ.
    pub packing_fraction: f64,
    /// Z.
    pub contact_number: f64,
    /// Z without rattlers.
    pub contact_number_nonrattler: f64,
    /// S2.
    pub nematic_order: f64,
    /// θ_{e·ŷ} in degrees.
    pub mean_angle_deg: f64,
    /// Stress tensor.
    pub stress: Stress,
    /// The shear stress τ in the reading the measurement set asked for.
    pub shear_stress: f64,
    /// Wall gap h (NaN without walls).
    pub wall_gap: f64,
    /// Shear stress the walls carry, in units of P: (F_x on the bottom wall, −F_x on the top
    /// wall) / L_x. In steady state both equal the bulk τ only if no particle between the wall
    /// and the window lags or leads the fluid (docs/MODEL-NOTES.md, "Which shear stress"). NaN
    /// without walls or when the stress is not measured.
    pub wall_shear: (f64, f64),
}

/// Indices of the mobile particles whose centres lie in the window.
pub fn window_particles(system: &System, window: &Window) -> Vec<usize> {
    let pos = system.positions();
    (0..system.n_mobile()).filter(|&i| window.contains(pos[i].y)).collect()
}

/// Packing fraction φ = Σ π a_i b_i / A over particles in the window.
pub fn packing_fraction(system: &System, window: &Window, inside: &[usize]) -> f64 {
    let (a, b) = (system.major_semi_axes(), system.minor_semi_axes());
    let area: f64 = inside.iter().map(|&i| PI * a[i] * b[i]).sum();
    area / window.area()
}

/// Contact count of every particle (walls included) at the current state.
pub fn contact_counts(system: Evaluated<'_>) -> Vec<u32> {
    let mut counts = vec![0u32; system.n_total()];
    for c in system.contacts() {
        counts[c.i] += 1;
        counts[c.j] += 1;
    }
    counts
}

/// Z over the window particles, and Z after iteratively dropping particles (of the whole
/// system, walls excepted) with fewer than 3 contacts.
pub fn contact_number(system: Evaluated<'_>, inside: &[usize]) -> (f64, f64) {
    let n = system.n_total();
    let groups: Vec<Group> = system.groups().to_vec();
    let edges: Vec<(usize, usize)> = system.contacts().map(|c| (c.i, c.j)).collect();
    let mut counts = vec![0u32; n];
    for &(i, j) in &edges {
        counts[i] += 1;
        counts[j] += 1;
    }
    if inside.is_empty() {
        return (0.0, 0.0);
    }
    let z = inside.iter().map(|&i| counts[i] as f64).sum::<f64>() / inside.len() as f64;
    // Rattlers: mobile particles with < 3 contacts, removed until none is left.
    let mut adjacency = vec![Vec::new(); n];
    for &(i, j) in &edges {
        adjacency[i].push(j);
        adjacency[j].push(i);
    }
    let mut alive = vec![true; n];
    let mut stack: Vec<usize> =
        (0..n).filter(|&i| groups[i] == Group::Mobile && counts[i] < 3).collect();
    while let Some(i) = stack.pop() {
        if !alive[i] {
            continue;
        }
        alive[i] = false;
        for &j in &adjacency[i] {
            if alive[j] {
                counts[j] -= 1;
                if groups[j] == Group::Mobile && counts[j] < 3 {
                    stack.push(j);
                }
            }
        }
    }
    let kept: Vec<usize> = inside.iter().cloned().filter(|&i| alive[i]).collect();
    let z_nr = if kept.is_empty() {
        0.0
    } else {
        kept.iter().map(|&i| counts[i] as f64).sum::<f64>() / kept.len() as f64
    };
    (z, z_nr)
}

/// S2 = |⟨e^{2iθ}⟩| and θ_{e·ŷ} (degrees) over the window particles.
pub fn orientation(system: &System, inside: &[usize]) -> (f64, f64) {
    orientation_order(inside.iter().map(|&i| system.direction(i)))
}

/// Stress tensor over contacts whose contact point lies in the window.
pub fn stress(system: Evaluated<'_>, window: &Window) -> Stress {
    let mut s = Stress::default();
    for c in system.contacts() {
        if !window.contains(c.point.1) {
            continue;
        }
        // r = r_i − r_j = −(r_j − r_i).
        let (rx, ry) = (-c.r.0, -c.r.1);
        s.xx += c.force.0 * rx;
        s.xy += c.force.0 * ry;
        s.yx += c.force.1 * rx;
        s.yy += c.force.1 * ry;
    }
    let area = window.area();
    Stress { xx: s.xx / area, xy: s.xy / area, yx: s.yx / area, yy: s.yy / area }
}

/// Take one sample of the quantities in `set`.
pub fn sample(system: Evaluated<'_>, window: &Window, set: MeasureSet) -> Sample {
    let inside = window_particles(&system, window);
    let nan = f64::NAN;
    let packing =
        if set.packing_fraction { packing_fraction(&system, window, &inside) } else { nan };
    let (z, z_nr) = if set.contact_number { contact_number(system, &inside) } else { (nan, nan) };
    let (s2, angle) = if set.orientation { orientation(&system, &inside) } else { (nan, nan) };
    let st = if set.stress {
        stress(system, window)
    } else {
        Stress { xx: nan, xy: nan, yx: nan, yy: nan }
    };
    let wall_shear = if set.stress && system.wall_gap().is_some() {
        let lx = system.lx();
        let ((bottom_x, _), (top_x, _)) = system.wall_forces();
        (bottom_x / lx, -top_x / lx)
    } else {
        (nan, nan)
    };
    Sample {
        step: system.steps(),
        time: system.time(),
        strain: system.strain(),
        accumulated_strain: system.accumulated_strain(),
        shear_rate: system.shear_rate(),
        packing_fraction: packing,
        contact_number: z,
        contact_number_nonrattler: z_nr,
        nematic_order: s2,
        mean_angle_deg: angle,
        stress: st,
        shear_stress: st.shear(set.shear_stress),
        wall_gap: system.wall_gap().unwrap_or(nan),
        wall_shear,
    }
}
