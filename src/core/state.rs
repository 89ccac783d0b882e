//! The state of a simulation as plain data: particle poses and shapes, the walls, the live
//! parameters, a contact as measurements see it, and [`SystemState`], the persistent state a
//! state file stores. No behaviour here beyond constructors: the step lives in
//! [`pipeline`](super::pipeline), the guards in [`guards`](super::guards).

use super::drive::DriveState;
use super::geometry::narrow_phase::PairWarmStart;
use super::params::ModelParams;

/// Three components of a particle's motion: velocities (u_x, u_y, ω), or the summed force and
/// torque (F_x, F_y, τ).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dof {
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
    /// Angular component.
    pub theta: f64,
}

/// Position and orientation of a particle: centre (x, y), major-axis angle θ (counter-clockwise
/// from +x, not wrapped), and the direction e = (cos θ, sin θ) integrated alongside.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    /// Centre x (wrapped into [0, L_x) at pair-list rebuilds only).
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Angle θ.
    pub theta: f64,
    /// e_x = cos θ.
    pub cos: f64,
    /// e_y = sin θ.
    pub sin: f64,
}

impl Pose {
    /// A pose with e computed from θ.
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        let (sin, cos) = theta.sin_cos();
        Pose { x, y, theta, cos, sin }
    }
}

/// A particle as given to [`System::new`](super::System::new).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Particle {
    /// Centre x.
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Major-axis angle θ from +x, counter-clockwise.
    pub theta: f64,
    /// Major semi-axis a.
    pub a: f64,
    /// Minor semi-axis b.
    pub b: f64,
}

/// One rigid wall: particles with centres on the wall line; they translate with the wall and do
/// not rotate.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WallRow {
    /// Particle centres' x at zero wall offset, in [0, L_x).
    pub x: Vec<f64>,
    /// Major semi-axes.
    pub a: Vec<f64>,
    /// Minor semi-axes.
    pub b: Vec<f64>,
    /// Fixed angles.
    pub theta: Vec<f64>,
}

impl WallRow {
    /// Number of wall particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether the row is empty.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

/// The two walls of a system.
#[derive(Clone, Debug, PartialEq)]
pub struct WallsSpec {
    /// Bottom wall, on the line y = 0.
    pub bottom: WallRow,
    /// Top wall.
    pub top: WallRow,
    /// Initial height of the top wall line, h.
    pub gap: f64,
}

/// Dynamic state of the walls.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WallState {
    /// Height of the top wall line (the bottom wall is at y = 0): the gap h.
    pub top_y: f64,
    /// Accumulated x displacement of the bottom wall, wrapped into [0, L_x) at rebuilds.
    pub bottom_offset: f64,
    /// Accumulated x displacement of the top wall, likewise.
    pub top_offset: f64,
}

/// Live-changeable parameters (see [`System::set_live`](super::System::set_live)).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LiveChange {
    /// New strain amplitude γ0 (oscillatory drives only).
    pub strain_amplitude: Option<f64>,
    /// New particle friction μp.
    pub friction: Option<f64>,
    /// New viscous number (J for steady, J' for oscillatory drives).
    pub viscous_number: Option<f64>,
}

/// The persistent state of a [`System`](super::System), as plain data (what a state file stores).
#[derive(Clone, Debug, PartialEq)]
pub struct SystemState {
    /// Model parameters.
    pub params: ModelParams,
    /// Periodic length L_x.
    pub lx: f64,
    /// Mobile, bottom-wall and top-wall particle counts.
    pub counts: [usize; 3],
    /// Pose of every particle.
    pub pose: Vec<Pose>,
    /// Major semi-axes.
    pub a: Vec<f64>,
    /// Minor semi-axes.
    pub b: Vec<f64>,
    /// Wall particles' base x.
    pub wall_base_x: Vec<f64>,
    /// Wall particles' image shift (0 or L_x).
    pub wall_image: Vec<f64>,
    /// Wall state, if there are walls.
    pub walls: Option<WallState>,
    /// Drive and phase.
    pub drive: DriveState,
    /// Time.
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// Accumulated strain γ_acc = ∫|γ̇| dt.
    pub accumulated_strain: f64,
    /// Pair list: i, j, x shift; i < j, sorted by (i, j).
    pub pairs: Vec<(u32, u32, f64)>,
    /// Positions at the last rebuild.
    pub ref_pos: Vec<(f64, f64)>,
    /// Angles at the last rebuild.
    pub ref_theta: Vec<f64>,
    /// Per-pair warm starts.
    pub warm: Vec<PairWarmStart>,
    /// Per-pair tangential springs (empty when frictionless).
    pub springs: Vec<f64>,
}

/// One contact, as seen by measurements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactView {
    /// Particle i.
    pub i: usize,
    /// Particle j.
    pub j: usize,
    /// Force on i from j.
    pub force: (f64, f64),
    /// r_j − r_i through the periodic image.
    pub r: (f64, f64),
    /// Contact point, absolute (x may lie outside [0, L_x) by up to a_i).
    pub point: (f64, f64),
    /// Normal n from j to i.
    pub normal: (f64, f64),
    /// Normal overlap δn.
    pub overlap: f64,
    /// Tangential spring ξ (0 when frictionless).
    pub spring: f64,
}
