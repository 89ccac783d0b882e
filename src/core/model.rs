//! [`Model`]: the live state of a simulation as the step sees it — parameters, particles, walls,
//! drive and clock, the pair list and the contact history. [`System`](super::System) owns one
//! next to the step pipeline's scratch buffers; the pipeline's functions take it apart from those
//! buffers, so neither file imports the other's owner.

use super::drive::DriveState;
use super::geometry::broad_phase::{Group, PairList};
use super::geometry::narrow_phase::PairWarmStart;
use super::guards::Guards;
use super::params::{Derived, ModelParams};
use super::state::{Dof, Pose, WallState};

/// The live state of a simulation (see the module docs).
#[derive(Clone, Debug)]
pub(super) struct Model {
    /// Model parameters.
    pub(super) params: ModelParams,
    /// Derived quantities (k_n, t0, δt, mobilities).
    pub(super) derived: Derived,
    /// Periodic length L_x.
    pub(super) lx: f64,
    /// Mobile particles N.
    pub(super) n_mobile: usize,
    /// Bottom-wall particles.
    pub(super) n_bottom: usize,
    /// Top-wall particles.
    pub(super) n_top: usize,
    /// Poses: mobile, then bottom-wall, then top-wall particles.
    pub(super) pose: Vec<Pose>,
    /// Major semi-axes.
    pub(super) a: Vec<f64>,
    /// Minor semi-axes.
    pub(super) b: Vec<f64>,
    /// Group of each particle.
    pub(super) group: Vec<Group>,
    /// 1/(4π η_f a b c_Mr) of each particle (divided by its drag law's torque factor).
    pub(super) rotational_mobility: Vec<f64>,
    /// The factor on each particle's printed translational mobility (1 as printed).
    pub(super) translational_scale: Vec<f64>,
    /// The top wall's drag ζ_w in units of 3π η_f c_fb (N_w as printed).
    pub(super) top_wall_drag: f64,
    /// Wall particles' x at zero wall offset.
    pub(super) wall_base_x: Vec<f64>,
    /// Wall particles' image shift (0 or L_x).
    pub(super) wall_image: Vec<f64>,
    /// Wall state, if there are walls.
    pub(super) walls: Option<WallState>,
    /// Drive and phase.
    pub(super) drive: DriveState,
    /// Time t.
    pub(super) time: f64,
    /// Steps taken.
    pub(super) steps: u64,
    /// Accumulated strain γ_acc = ∫|γ̇| dt.
    pub(super) accumulated_strain: f64,
    /// Constant external forces (analytic tests).
    pub(super) external_force: Option<Vec<Dof>>,
    /// Step guards in force.
    pub(super) guards: Guards,
    /// The pair list (Verlet list with image shifts).
    pub(super) pairs: PairList,
    /// Positions at the last rebuild.
    pub(super) ref_pos: Vec<(f64, f64)>,
    /// Angles at the last rebuild (the pruned list's rotation allowance).
    pub(super) ref_theta: Vec<f64>,
    /// Per-pair warm starts of the narrow phase.
    pub(super) warm: Vec<PairWarmStart>,
    /// Per-pair tangential springs ξ (empty when frictionless).
    pub(super) springs: Vec<f64>,
}

impl Model {
    /// Number of particles including walls.
    pub(super) fn n_total(&self) -> usize {
        self.pose.len()
    }

    /// Range of bottom-wall particle indices.
    pub(super) fn bottom_wall_range(&self) -> std::ops::Range<usize> {
        self.n_mobile..self.n_mobile + self.n_bottom
    }

    /// Range of top-wall particle indices.
    pub(super) fn top_wall_range(&self) -> std::ops::Range<usize> {
        self.n_mobile + self.n_bottom..self.n_total()
    }
}
