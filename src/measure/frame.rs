//! A frame snapshot: the plain data a picture of the system needs (shapes, colours' inputs,
//! optional force network, the numbers of the overlay). The renderer, the `.rrd` writer and the
//! viewer all read this, never the simulation itself.

use crate::core::geometry::broad_phase::Group;
use crate::core::{Evaluated, System};

/// One particle as drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleShape {
    /// Centre x, wrapped into [0, L_x).
    pub x: f32,
    /// Centre y.
    pub y: f32,
    /// Major semi-axis.
    pub a: f32,
    /// Minor semi-axis.
    pub b: f32,
    /// Major-axis direction (cos θ, sin θ).
    pub dir: [f32; 2],
    /// Number of contacts.
    pub contacts: u8,
    /// Whether it belongs to a wall.
    pub wall: bool,
}

/// One contact of the force network: centre to centre, with its normal force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceLine {
    /// From (x, y).
    pub from: [f32; 2],
    /// To (x, y) (the partner's centre through the periodic image).
    pub to: [f32; 2],
    /// |f_n| in units of P d̄.
    pub force: f32,
}

/// The numbers shown with a frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameInfo {
    /// What the scene is (e.g. "μp = 0.4, pre-sheared").
    pub label: String,
    /// Strain amplitude γ0 (oscillatory drives).
    pub strain_amplitude: Option<f64>,
    /// Friction μp.
    pub friction: f64,
    /// Viscous number J or J'.
    pub viscous_number: Option<f64>,
    /// Accumulated strain γ_acc.
    pub accumulated_strain: f64,
    /// S2.
    pub nematic_order: f64,
    /// φ.
    pub packing_fraction: f64,
    /// Z.
    pub contact_number: f64,
    /// θ_{e·ŷ} in degrees.
    pub mean_angle_deg: f64,
    /// A short note (e.g. a fidelity warning).
    pub note: Option<String>,
}

impl FrameInfo {
    /// The numbers of `system` now: its drive (γ0, J) and μp as the system has them (live
    /// changes included), its γ_acc, and φ, Z, S2, θ from its latest sample `s`. No note.
    pub fn of(system: &System, label: impl Into<String>, s: &crate::measure::Sample) -> FrameInfo {
        let (strain_amplitude, viscous_number) = system.drive().drive.parameters();
        FrameInfo {
            label: label.into(),
            strain_amplitude,
            friction: system.params().friction,
            viscous_number,
            accumulated_strain: system.accumulated_strain(),
            nematic_order: s.nematic_order,
            packing_fraction: s.packing_fraction,
            contact_number: s.contact_number,
            mean_angle_deg: s.mean_angle_deg,
            note: None,
        }
    }
}

/// A picture of the system at one instant.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameSnapshot {
    /// Periodic length L_x.
    pub lx: f32,
    /// Lowest and highest y to show (the wall lines, padded by the wall particles' size).
    pub y_range: [f32; 2],
    /// Wall lines (bottom, top), if any.
    pub walls: Option<[f32; 2]>,
    /// Particles, mobile and wall.
    pub particles: Vec<ParticleShape>,
    /// Force network, when asked for.
    pub forces: Option<Vec<ForceLine>>,
    /// Overlay numbers.
    pub info: FrameInfo,
}

/// What to capture.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CaptureOptions {
    /// Per-particle contact counts (for colouring by contact number).
    pub contacts: bool,
    /// The force network.
    pub forces: bool,
}

impl FrameSnapshot {
    /// Capture the system's shapes (and its contacts if `options` asks for them).
    pub fn capture(
        system: Evaluated<'_>,
        options: CaptureOptions,
        info: FrameInfo,
    ) -> FrameSnapshot {
        let lx = system.lx();
        let n = system.n_total();
        let mut contacts = vec![0u8; n];
        let mut forces = options.forces.then(Vec::new);
        if options.contacts || options.forces {
            let pos: Vec<(f64, f64)> = system.positions().iter().map(|p| (p.x, p.y)).collect();
            for c in system.contacts() {
                contacts[c.i] = contacts[c.i].saturating_add(1);
                contacts[c.j] = contacts[c.j].saturating_add(1);
                if let Some(f) = &mut forces {
                    let (xi, yi) = pos[c.i];
                    let x0 = xi.rem_euclid(lx);
                    let fn_mag = c.force.0 * c.normal.0 + c.force.1 * c.normal.1;
                    f.push(ForceLine {
                        from: [x0 as f32, yi as f32],
                        to: [(x0 + c.r.0) as f32, (yi + c.r.1) as f32],
                        force: fn_mag.abs() as f32,
                    });
                }
            }
        }
        let (a, b) = (system.major_semi_axes(), system.minor_semi_axes());
        let groups = system.groups();
        let particles = system
            .positions()
            .iter()
            .enumerate()
            .map(|(k, p)| ParticleShape {
                x: p.x.rem_euclid(lx) as f32,
                y: p.y as f32,
                a: a[k] as f32,
                b: b[k] as f32,
                dir: {
                    let (c, s) = system.direction(k);
                    [c as f32, s as f32]
                },
                contacts: contacts[k],
                wall: groups[k] != Group::Mobile,
            })
            .collect::<Vec<_>>();
        let a_max = a.iter().cloned().fold(0.0, f64::max) as f32;
        let (y_range, walls) = match system.wall_gap() {
            Some(h) => ([-a_max, h as f32 + a_max], Some([0.0, h as f32])),
            None => {
                let (lo, hi) = particles
                    .iter()
                    .fold((f32::MAX, f32::MIN), |(l, h), p| (l.min(p.y), h.max(p.y)));
                ([lo - a_max, hi + a_max], None)
            }
        };
        FrameSnapshot { lx: lx as f32, y_range, walls, particles, forces, info }
    }
}
