//! The simulated system and its time step (MODEL.md, "Forces and torques", "Fluid and motion",
//! "Walls and drive").
//!
//! A [`System`] holds N mobile ellipses and, optionally, two rough walls made of rigid rows of wall
//! ellipses: the bottom wall fixed at y = 0, the top wall at y = h overdamped under the imposed
//! pressure, ζ_w ẏ_w = Σ F_y − P L_x with ζ_w = N_w 3π η_f c_fb. The domain is periodic in x.
//! Particles are indexed mobile first, then bottom-wall, then top-wall particles.
//!
//! One step (Heun):
//! 1. rebuild the pair list if some particle moved more than half the skin;
//! 2. stage 0 at (S_n, t_n): pair pass (contact forces), particle pass (gather, overdamped
//!    velocities u = u_f(y) + mobility·F, ω from the torque and the vorticity, Euler predictor);
//! 3. stage 1 at (S*, t_n + δt): the same with the predicted springs ξ* = ξ_n + δt v_t, then the
//!    corrector S_{n+1} = S_n + δt (v0 + v1)/2 for positions, angles, walls and springs.
//!
//! Evaluations are pure functions of the state (warm starts are read from the state and written
//! to stage scratch, committed only at the end of the step), so an evaluation requested for a
//! measurement between steps is reused by the next step and changes nothing: a measured run and
//! an unmeasured run are bit-identical, and so is a run saved and reloaded at any step.

use super::drive::{Drive, DriveState};
use super::error::CoreError;
use super::geometry::Ellipse;
use super::geometry::broad_phase::{CellList, Group, PairList, build_incidence};
use super::geometry::narrow_phase::{
    ContactGeometry, PairWarmStart, contact_discs, contact_ellipses,
};
use super::parallel;
use super::params::{Derived, Integrator, ModelParams};
use super::units::{FLUID_VISCOSITY, PRESSURE};
use std::f64::consts::{PI, TAU};
use std::time::Instant;

/// Three degrees of freedom of a particle: (x, y, θ), or velocities (u_x, u_y, ω), or the summed
/// contact force and torque (F_x, F_y, τ).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dof {
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
    /// Angular component.
    pub theta: f64,
}

/// A particle as given to [`System::new`].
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
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WallState {
    /// Height of the top wall line (the bottom wall is at y = 0): the gap h.
    pub top_y: f64,
    /// Accumulated x displacement of the bottom wall, wrapped into [0, L_x) at rebuilds.
    pub bottom_offset: f64,
    /// Accumulated x displacement of the top wall, likewise.
    pub top_offset: f64,
}

/// Velocities of the walls at one stage.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct WallVelocity {
    top_vy: f64,
    bottom_vx: f64,
    top_vx: f64,
}

/// Live-changeable parameters (see [`System::set_live`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LiveChange {
    /// New strain amplitude γ0 (oscillatory drives only).
    pub strain_amplitude: Option<f64>,
    /// New particle friction μp.
    pub friction: Option<f64>,
    /// New viscous number (J for steady, J' for oscillatory drives).
    pub viscous_number: Option<f64>,
}

/// What one pair produced at one evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairOut {
    /// Contact force on i from j, x (zero if not in contact).
    pub fx: f64,
    /// Contact force on i from j, y.
    pub fy: f64,
    /// Torque on i, (c − r_i) × f.
    pub torque_i: f64,
    /// Torque on j, (c − r_j) × (−f).
    pub torque_j: f64,
    /// Centre-to-centre vector r_j − r_i through the periodic image, x.
    pub rx: f64,
    /// The same, y.
    pub ry: f64,
    /// Contact geometry (overlap 0 if not in contact).
    pub geometry: ContactGeometryOut,
    /// Tangential spring ξ after the Coulomb cap (frictional systems).
    pub spring: f64,
    /// Warm start for the next evaluation.
    pub warm: PairWarmStart,
}

/// [`ContactGeometry`] with a Default (all zero: no contact).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactGeometryOut {
    /// Normal overlap δn (0: no contact).
    pub overlap: f64,
    /// Normal n from j to i, x.
    pub nx: f64,
    /// Normal, y.
    pub ny: f64,
    /// Contact point relative to the centre of i, x.
    pub cx: f64,
    /// Contact point relative to the centre of i, y.
    pub cy: f64,
}

impl From<ContactGeometry> for ContactGeometryOut {
    fn from(g: ContactGeometry) -> Self {
        ContactGeometryOut {
            overlap: g.overlap,
            nx: g.nx,
            ny: g.ny,
            cx: g.cx,
            cy: g.cy,
        }
    }
}

/// Per-particle scratch of a step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Kinematics {
    /// Start-of-step configuration (Heun).
    pos0: Dof,
    /// Velocities at stages 0 and 1.
    vel: [Dof; 2],
    /// Contact force and torque at the last evaluation.
    force: Dof,
}

/// Wall-clock time spent in each part of the step, for profiles.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepCounters {
    /// Steps taken.
    pub steps: u64,
    /// Pair-list rebuilds.
    pub rebuilds: u64,
    /// Seconds in rebuilds (cell list, sort, history transfer).
    pub rebuild_secs: f64,
    /// Seconds in pair passes (narrow phase and contact forces).
    pub pair_secs: f64,
    /// Seconds in particle passes (force gather, velocities, integration).
    pub particle_secs: f64,
    /// Seconds in the tangential-spring passes.
    pub spring_secs: f64,
    /// Pair evaluations.
    pub pair_evaluations: u64,
    /// Contact evaluations (pairs found overlapping).
    pub contact_evaluations: u64,
}

/// Reports of one pass, reduced over chunks with order-independent operations.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct PassReport {
    contacts: u64,
    max_overlap_ratio: f64,
    max_displacement2: f64,
    nonfinite: bool,
}

impl PassReport {
    fn merge(a: PassReport, b: PassReport) -> PassReport {
        PassReport {
            contacts: a.contacts + b.contacts,
            max_overlap_ratio: a.max_overlap_ratio.max(b.max_overlap_ratio),
            max_displacement2: a.max_displacement2.max(b.max_displacement2),
            nonfinite: a.nonfinite || b.nonfinite,
        }
    }
}

/// How the particle pass integrates after computing velocities.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Advance {
    /// Velocities only (an evaluation between steps).
    None,
    /// Save S_n, then S* = S_n + δt v0.
    Predictor,
    /// S_{n+1} = S_n + δt (v0 + v1)/2.
    Corrector,
    /// S_{n+1} = S_n + δt v0.
    Euler,
}

const PAIR_CHUNK: usize = 256;
const PARTICLE_CHUNK: usize = 128;

/// The complete state of a simulation plus its scratch memory.
#[derive(Clone, Debug)]
pub struct System {
    params: ModelParams,
    derived: Derived,
    lx: f64,
    n_mobile: usize,
    n_bottom: usize,
    n_top: usize,
    pos: Vec<Dof>,
    a: Vec<f64>,
    b: Vec<f64>,
    group: Vec<Group>,
    wall_base_x: Vec<f64>,
    wall_image: Vec<f64>,
    walls: Option<WallState>,
    drive: DriveState,
    time: f64,
    steps: u64,
    accumulated_strain: f64,
    external_force: Option<Vec<Dof>>,
    pairs: PairList,
    ref_pos: Vec<(f64, f64)>,
    warm: Vec<PairWarmStart>,
    springs: Vec<f64>,
    // Scratch.
    bodies: Vec<Ellipse>,
    kin: Vec<Kinematics>,
    stage: [Vec<PairOut>; 2],
    wall_velocity: [WallVelocity; 2],
    walls0: WallState,
    stage0_current: bool,
    last_report: PassReport,
    cells: CellList,
    counters: StepCounters,
}

/// The persistent state of a [`System`], as plain data (what a state file stores).
#[derive(Clone, Debug, PartialEq)]
pub struct SystemState {
    /// Model parameters.
    pub params: ModelParams,
    /// Periodic length L_x.
    pub lx: f64,
    /// Mobile, bottom-wall and top-wall particle counts.
    pub counts: [usize; 3],
    /// (x, y, θ) of every particle.
    pub pos: Vec<Dof>,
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
    /// Pair list: i, j, x shift.
    pub pairs: Vec<(u32, u32, f64)>,
    /// Positions at the last rebuild.
    pub ref_pos: Vec<(f64, f64)>,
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

impl System {
    /// A system of `particles` (mobile) with optional walls, in a domain periodic in x with
    /// length `lx`, at rest under `drive`.
    pub fn new(
        params: ModelParams,
        lx: f64,
        particles: &[Particle],
        walls: Option<WallsSpec>,
        drive: Drive,
    ) -> Result<System, CoreError> {
        params.validate()?;
        drive.validate()?;
        let n_mobile = particles.len();
        let (n_bottom, n_top) = walls
            .as_ref()
            .map_or((0, 0), |w| (w.bottom.len(), w.top.len()));
        let total = n_mobile + n_bottom + n_top;
        let mut pos = Vec::with_capacity(total);
        let mut a = Vec::with_capacity(total);
        let mut b = Vec::with_capacity(total);
        let mut group = Vec::with_capacity(total);
        for p in particles {
            pos.push(Dof {
                x: p.x,
                y: p.y,
                theta: p.theta,
            });
            a.push(p.a);
            b.push(p.b);
            group.push(Group::Mobile);
        }
        let mut wall_base_x = Vec::new();
        let mut wall_state = None;
        if let Some(w) = &walls {
            for (row, g, y) in [
                (&w.bottom, Group::BottomWall, 0.0),
                (&w.top, Group::TopWall, w.gap),
            ] {
                for k in 0..row.len() {
                    pos.push(Dof {
                        x: row.x[k],
                        y,
                        theta: row.theta[k],
                    });
                    a.push(row.a[k]);
                    b.push(row.b[k]);
                    group.push(g);
                    wall_base_x.push(row.x[k]);
                }
            }
            if w.top.is_empty() {
                return Err(CoreError::Setup("the top wall has no particles".into()));
            }
            wall_state = Some(WallState {
                top_y: w.gap,
                bottom_offset: 0.0,
                top_offset: 0.0,
            });
        }
        let wall_image = vec![0.0; wall_base_x.len()];
        for k in 0..total {
            let ok = a[k] > 0.0 && b[k] > 0.0 && b[k] <= a[k] && a[k].is_finite();
            if !ok {
                return Err(CoreError::Setup(format!(
                    "particle {k} has semi-axes a = {}, b = {} (need a ≥ b > 0)",
                    a[k], b[k]
                )));
            }
            let ratio = a[k] / b[k];
            if (ratio - params.aspect_ratio).abs() > 1e-9 * params.aspect_ratio {
                return Err(CoreError::Setup(format!(
                    "particle {k} has a/b = {ratio}, but the model's aspect ratio is {}",
                    params.aspect_ratio
                )));
            }
            if !(pos[k].x.is_finite() && pos[k].y.is_finite() && pos[k].theta.is_finite()) {
                return Err(CoreError::Setup(format!(
                    "particle {k} has a non-finite position"
                )));
            }
        }
        let a_max = a.iter().cloned().fold(0.0, f64::max);
        let lx_min = 2.0 * (2.0 * a_max + params.skin);
        if !(lx >= lx_min && lx.is_finite()) {
            return Err(CoreError::Setup(format!(
                "periodic length L_x = {lx} is too short: each pair needs a unique periodic image, \
                 L_x ≥ 2(2 a_max + skin) = {lx_min}"
            )));
        }
        let derived = Derived::new(&params);
        let mut system = System {
            params,
            derived,
            lx,
            n_mobile,
            n_bottom,
            n_top,
            pos,
            a,
            b,
            group,
            wall_base_x,
            wall_image,
            walls: wall_state,
            drive: DriveState::new(drive, 0.0),
            time: 0.0,
            steps: 0,
            accumulated_strain: 0.0,
            external_force: None,
            pairs: PairList::default(),
            ref_pos: Vec::new(),
            warm: Vec::new(),
            springs: Vec::new(),
            bodies: vec![Ellipse::default(); total],
            kin: vec![Kinematics::default(); total],
            stage: [Vec::new(), Vec::new()],
            wall_velocity: [WallVelocity::default(); 2],
            walls0: WallState::default(),
            stage0_current: false,
            last_report: PassReport::default(),
            cells: CellList::default(),
            counters: StepCounters::default(),
        };
        system.place_wall_particles();
        system.rebuild();
        Ok(system)
    }

    // ----- accessors -------------------------------------------------------------------------

    /// Model parameters.
    pub fn params(&self) -> &ModelParams {
        &self.params
    }

    /// Derived quantities (k_n, t0, δt, mobilities).
    pub fn derived(&self) -> &Derived {
        &self.derived
    }

    /// Periodic length L_x.
    pub fn lx(&self) -> f64 {
        self.lx
    }

    /// Number of mobile particles N.
    pub fn n_mobile(&self) -> usize {
        self.n_mobile
    }

    /// Number of particles including walls.
    pub fn n_total(&self) -> usize {
        self.pos.len()
    }

    /// Range of bottom-wall particle indices.
    pub fn bottom_wall_range(&self) -> std::ops::Range<usize> {
        self.n_mobile..self.n_mobile + self.n_bottom
    }

    /// Range of top-wall particle indices.
    pub fn top_wall_range(&self) -> std::ops::Range<usize> {
        self.n_mobile + self.n_bottom..self.n_total()
    }

    /// Positions (x, y, θ) of all particles (x is not wrapped between pair-list rebuilds).
    pub fn positions(&self) -> &[Dof] {
        &self.pos
    }

    /// Major semi-axes.
    pub fn major_semi_axes(&self) -> &[f64] {
        &self.a
    }

    /// Minor semi-axes.
    pub fn minor_semi_axes(&self) -> &[f64] {
        &self.b
    }

    /// Group of each particle.
    pub fn groups(&self) -> &[Group] {
        &self.group
    }

    /// Wall state, if the system has walls.
    pub fn walls(&self) -> Option<WallState> {
        self.walls
    }

    /// Gap h between the wall lines (None without walls).
    pub fn wall_gap(&self) -> Option<f64> {
        self.walls.map(|w| w.top_y)
    }

    /// The drive and its phase.
    pub fn drive(&self) -> &DriveState {
        &self.drive
    }

    /// Time t.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Accumulated strain γ_acc = ∫|γ̇| dt.
    pub fn accumulated_strain(&self) -> f64 {
        self.accumulated_strain
    }

    /// Current shear rate γ̇(t).
    pub fn shear_rate(&self) -> f64 {
        self.drive.shear_rate(self.time)
    }

    /// Current imposed strain γ(t).
    pub fn strain(&self) -> f64 {
        self.drive.strain(self.time)
    }

    /// Step timings and counts.
    pub fn counters(&self) -> &StepCounters {
        &self.counters
    }

    /// Reset the step counters.
    pub fn reset_counters(&mut self) {
        self.counters = StepCounters::default();
    }

    /// Number of listed pairs.
    pub fn pair_count(&self) -> usize {
        self.pairs.len()
    }

    /// Largest δn/d̄_pair over contacts at the last evaluation (d̄_pair = b_i + b_j, the smallest
    /// extent of the pair).
    pub fn max_overlap_ratio(&self) -> f64 {
        self.last_report.max_overlap_ratio
    }

    /// Apply constant external forces (and torques in `theta`) to the mobile particles, for
    /// analytic tests; `None` removes them.
    pub fn set_external_force(&mut self, forces: Option<Vec<Dof>>) -> Result<(), CoreError> {
        if let Some(f) = &forces {
            if f.len() != self.n_mobile {
                return Err(CoreError::Setup(format!(
                    "external forces for {} particles, but the system has {}",
                    f.len(),
                    self.n_mobile
                )));
            }
        }
        self.external_force = forces;
        self.stage0_current = false;
        Ok(())
    }

    /// Change the live parameters (γ0, μp, J) between steps. The drive keeps its phase, and the
    /// contact history is kept: springs are created (at zero) when friction is switched on and
    /// dropped when it is switched off. Rejects invalid values and leaves the system unchanged.
    pub fn set_live(&mut self, change: LiveChange) -> Result<(), CoreError> {
        let mut drive = self.drive.drive;
        match &mut drive {
            Drive::None => {
                if change.strain_amplitude.is_some() || change.viscous_number.is_some() {
                    return Err(CoreError::Setup(
                        "the system has no shear drive to change".into(),
                    ));
                }
            }
            Drive::Steady { viscous_number } => {
                if change.strain_amplitude.is_some() {
                    return Err(CoreError::Setup(
                        "steady shear has no strain amplitude to change".into(),
                    ));
                }
                if let Some(j) = change.viscous_number {
                    *viscous_number = j;
                }
            }
            Drive::Oscillatory {
                strain_amplitude,
                viscous_number,
            } => {
                if let Some(g) = change.strain_amplitude {
                    *strain_amplitude = g;
                }
                if let Some(j) = change.viscous_number {
                    *viscous_number = j;
                }
            }
        }
        drive.validate()?;
        let mut params = self.params.clone();
        if let Some(mu) = change.friction {
            params.friction = mu;
        }
        params.validate()?;
        if drive != self.drive.drive {
            self.drive.change(drive, self.time);
        }
        let was_frictional = self.params.friction > 0.0;
        self.params = params;
        let frictional = self.params.friction > 0.0;
        if frictional && !was_frictional {
            self.springs = vec![0.0; self.pairs.len()];
        } else if !frictional {
            self.springs = Vec::new();
        }
        self.stage0_current = false;
        Ok(())
    }

    /// Replace the drive (a new protocol stage, e.g. stop shearing after a pre-shear); the phase
    /// and the strain restart from zero at the current time.
    pub fn set_drive(&mut self, drive: Drive) -> Result<(), CoreError> {
        drive.validate()?;
        self.drive = DriveState::new(drive, self.time);
        self.stage0_current = false;
        Ok(())
    }

    /// Change stiffness, time step, integrator or wall drag (a preparation schedule's stages).
    /// The contact history is kept.
    pub fn set_params(&mut self, params: ModelParams) -> Result<(), CoreError> {
        params.validate()?;
        if params.aspect_ratio != self.params.aspect_ratio {
            return Err(CoreError::Setup(
                "the aspect ratio of a system cannot change".into(),
            ));
        }
        let live = LiveChange {
            friction: Some(params.friction),
            ..Default::default()
        };
        let skin_changed = params.skin != self.params.skin;
        let mut p = params;
        p.friction = self.params.friction;
        self.params = p;
        self.derived = Derived::new(&self.params);
        self.set_live(live)?;
        if skin_changed {
            self.rebuild();
        }
        Ok(())
    }

    /// Reset time, step count, accumulated strain and drive phase to zero (the start of a run
    /// after a preparation).
    pub fn reset_clock(&mut self) {
        self.time = 0.0;
        self.steps = 0;
        self.accumulated_strain = 0.0;
        self.drive = DriveState::new(self.drive.drive, 0.0);
        self.stage0_current = false;
    }

    // ----- evaluation ------------------------------------------------------------------------

    /// Evaluate contact forces and velocities at the current state if not already done; the next
    /// step reuses them.
    pub fn ensure_evaluated(&mut self) {
        if !self.stage0_current {
            self.evaluate_stage(0, Advance::None);
            self.stage0_current = true;
        }
    }

    /// Contacts at the current state (evaluates if needed).
    pub fn contacts(&mut self) -> impl Iterator<Item = ContactView> + '_ {
        self.ensure_evaluated();
        let (pairs, pos) = (&self.pairs, &self.pos);
        self.stage[0]
            .iter()
            .enumerate()
            .filter(|(_, o)| o.geometry.overlap > 0.0)
            .map(move |(k, o)| {
                let i = pairs.i[k] as usize;
                let j = pairs.j[k] as usize;
                let g = &o.geometry;
                ContactView {
                    i,
                    j,
                    force: (o.fx, o.fy),
                    r: (o.rx, o.ry),
                    point: (pos[i].x + g.cx, pos[i].y + g.cy),
                    normal: (g.nx, g.ny),
                    overlap: g.overlap,
                    spring: o.spring,
                }
            })
    }

    /// Summed contact force and torque (F_x, F_y, τ) on each particle at the current state.
    pub fn contact_forces(&mut self) -> Vec<Dof> {
        self.ensure_evaluated();
        self.kin.iter().map(|k| k.force).collect()
    }

    /// Velocities (u_x, u_y, ω) of all particles at the current state.
    pub fn velocities(&mut self) -> Vec<Dof> {
        self.ensure_evaluated();
        self.kin.iter().map(|k| k.vel[0]).collect()
    }

    /// Velocity of the top wall, ẏ_w, at the current state.
    pub fn top_wall_velocity(&mut self) -> f64 {
        self.ensure_evaluated();
        self.wall_velocity[0].top_vy
    }

    /// Total contact force on the bottom and on the top wall at the current state.
    pub fn wall_forces(&mut self) -> ((f64, f64), (f64, f64)) {
        self.ensure_evaluated();
        let sum = |range: std::ops::Range<usize>| {
            range.fold((0.0, 0.0), |(fx, fy), p| {
                (fx + self.kin[p].force.x, fy + self.kin[p].force.y)
            })
        };
        (sum(self.bottom_wall_range()), sum(self.top_wall_range()))
    }

    // ----- stepping --------------------------------------------------------------------------

    /// Advance one time step. Fails (leaving the state at the failed step) if the step produced
    /// non-finite values.
    pub fn step(&mut self) -> Result<(), CoreError> {
        if self.needs_rebuild() {
            self.rebuild();
        }
        let dt = self.derived.dt;
        let t0 = self.time;
        let report = match self.params.integrator {
            Integrator::Euler => {
                let mut r = if self.stage0_current {
                    self.particle_pass(0, Advance::Euler)
                } else {
                    self.evaluate_stage(0, Advance::Euler)
                };
                r.max_displacement2 = r.max_displacement2.max(self.advance_walls(Advance::Euler));
                self.commit_springs(Integrator::Euler);
                self.commit_warm(0);
                r
            }
            Integrator::Heun => {
                let r0 = if self.stage0_current {
                    self.particle_pass(0, Advance::Predictor)
                } else {
                    self.evaluate_stage(0, Advance::Predictor)
                };
                self.advance_walls(Advance::Predictor);
                self.time = t0 + dt;
                let mut r = self.evaluate_stage(1, Advance::Corrector);
                r.max_displacement2 = r
                    .max_displacement2
                    .max(self.advance_walls(Advance::Corrector));
                r.nonfinite |= r0.nonfinite;
                self.commit_springs(Integrator::Heun);
                self.commit_warm(1);
                r
            }
        };
        self.time = t0 + dt;
        let g0 = self.drive.shear_rate(t0).abs();
        let g1 = self.drive.shear_rate(t0 + dt).abs();
        self.accumulated_strain += match self.params.integrator {
            Integrator::Heun => 0.5 * dt * (g0 + g1),
            Integrator::Euler => dt * g0,
        };
        self.steps += 1;
        self.counters.steps += 1;
        self.stage0_current = false;
        self.last_report = report;
        if report.nonfinite || !self.walls.is_none_or(|w| w.top_y.is_finite()) {
            return Err(CoreError::Numerical(format!(
                "non-finite position or velocity at step {} (t = {})",
                self.steps, self.time
            )));
        }
        Ok(())
    }

    /// Run `n` steps.
    pub fn run(&mut self, n: u64) -> Result<(), CoreError> {
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }

    fn needs_rebuild(&self) -> bool {
        let half_skin = 0.5 * self.params.skin;
        self.last_report.max_displacement2 > half_skin * half_skin
    }

    /// Evaluate one stage: pair pass then particle pass.
    fn evaluate_stage(&mut self, s: usize, advance: Advance) -> PassReport {
        let pair_report = self.pair_pass(s);
        let particle_report = self.particle_pass(s, advance);
        PassReport::merge(pair_report, particle_report)
    }

    /// Fluid shear rate and the middle line y_mid at the current (stage) state.
    fn flow(&self) -> (f64, f64) {
        let rate = self.drive.shear_rate(self.time);
        let y_mid = self.walls.map_or(0.0, |w| 0.5 * w.top_y);
        (rate, y_mid)
    }

    fn pair_pass(&mut self, s: usize) -> PassReport {
        let start = Instant::now();
        let npairs = self.pairs.len();
        let (stage0, stage1) = self.stage.split_at_mut(1);
        let (out, prev): (&mut Vec<PairOut>, Option<&Vec<PairOut>>) = if s == 0 {
            (&mut stage0[0], None)
        } else {
            (&mut stage1[0], Some(&stage0[0]))
        };
        out.resize(npairs, PairOut::default());
        let ctx = PairContext {
            bodies: &self.bodies,
            pairs: &self.pairs,
            warm_in: match prev {
                Some(p) => WarmSource::Stage(p),
                None => WarmSource::History(&self.warm),
            },
            springs: &self.springs,
            kin: &self.kin,
            kn: self.derived.normal_stiffness,
            kt: self.derived.tangential_stiffness,
            friction: self.params.friction,
            dt: self.derived.dt,
        };
        let frictional = self.params.friction > 0.0;
        let discs = self.params.aspect_ratio == 1.0;
        let report = match (discs, frictional) {
            (true, true) => run_pairs::<DiscShape, true>(&ctx, out),
            (true, false) => run_pairs::<DiscShape, false>(&ctx, out),
            (false, true) => run_pairs::<EllipseShape, true>(&ctx, out),
            (false, false) => run_pairs::<EllipseShape, false>(&ctx, out),
        };
        self.counters.pair_secs += start.elapsed().as_secs_f64();
        self.counters.pair_evaluations += npairs as u64;
        self.counters.contact_evaluations += report.contacts;
        report
    }

    /// Gather forces, compute velocities and advance the mobile particles; then the walls.
    fn particle_pass(&mut self, s: usize, advance: Advance) -> PassReport {
        let start = Instant::now();
        let (rate, y_mid) = self.flow();
        let n = self.n_mobile;
        let derived = self.derived;
        let ctx = ParticleContext {
            stage: &self.stage[s],
            pairs: &self.pairs,
            external: self.external_force.as_deref(),
            a: &self.a,
            b: &self.b,
            ref_pos: &self.ref_pos,
            shear_rate: rate,
            y_mid,
            vorticity: -0.5 * rate,
            mobility_major: derived.mobility_major,
            mobility_minor: derived.mobility_minor,
            c_ma: derived.drag.c_ma,
            c_mb: derived.drag.c_mb,
            c_mr: derived.drag.c_mr,
            dt: derived.dt,
            s,
            advance,
            discs: self.params.aspect_ratio == 1.0,
        };
        let report = {
            let pos = &mut self.pos[..n];
            let kin = &mut self.kin[..n];
            let bodies = &mut self.bodies[..n];
            parallel::map_reduce_chunks3(
                pos,
                kin,
                bodies,
                PARTICLE_CHUNK,
                |base, pos, kin, bodies| ctx.run(base, pos, kin, bodies),
                PassReport::merge,
            )
            .unwrap_or_default()
        };
        // Wall particles: gather their contact forces (the top wall's F_y drives it).
        for p in n..self.n_total() {
            let (f, _) = gather(&self.stage[s], &self.pairs, p);
            self.kin[p].force = f;
        }
        if let Some(w) = self.walls {
            let top = self.top_wall_range();
            let fy: f64 = top.clone().map(|p| self.kin[p].force.y).sum();
            let zeta =
                self.n_top as f64 * self.derived.drag.drag_minor() * self.params.wall_drag_scale;
            let top_vy = (fy - PRESSURE * self.lx) / zeta;
            let h = w.top_y;
            let v = WallVelocity {
                top_vy,
                bottom_vx: -0.5 * rate * h,
                top_vx: 0.5 * rate * h,
            };
            self.wall_velocity[s] = v;
            for p in self.bottom_wall_range() {
                self.kin[p].vel[s] = Dof {
                    x: v.bottom_vx,
                    y: 0.0,
                    theta: 0.0,
                };
            }
            for p in top {
                self.kin[p].vel[s] = Dof {
                    x: v.top_vx,
                    y: v.top_vy,
                    theta: 0.0,
                };
            }
        }
        self.counters.particle_secs += start.elapsed().as_secs_f64();
        report
    }

    /// Advance the wall state with the stage velocities and move the wall particles.
    fn advance_walls(&mut self, advance: Advance) -> f64 {
        let Some(mut w) = self.walls else { return 0.0 };
        let dt = self.derived.dt;
        let v0 = self.wall_velocity[0];
        match advance {
            Advance::None => return 0.0,
            Advance::Predictor => {
                self.walls0 = w;
                w.top_y += dt * v0.top_vy;
                w.bottom_offset += dt * v0.bottom_vx;
                w.top_offset += dt * v0.top_vx;
            }
            Advance::Corrector => {
                let v1 = self.wall_velocity[1];
                let w0 = self.walls0;
                w.top_y = w0.top_y + 0.5 * dt * (v0.top_vy + v1.top_vy);
                w.bottom_offset = w0.bottom_offset + 0.5 * dt * (v0.bottom_vx + v1.bottom_vx);
                w.top_offset = w0.top_offset + 0.5 * dt * (v0.top_vx + v1.top_vx);
            }
            Advance::Euler => {
                w.top_y += dt * v0.top_vy;
                w.bottom_offset += dt * v0.bottom_vx;
                w.top_offset += dt * v0.top_vx;
            }
        }
        self.walls = Some(w);
        self.place_wall_particles();
        // Wall particles count towards the skin criterion too.
        let mut d2max = 0.0_f64;
        for p in self.n_mobile..self.n_total() {
            let (rx, ry) = self.ref_pos[p];
            let dx = self.pos[p].x - rx;
            let dy = self.pos[p].y - ry;
            d2max = d2max.max(dx * dx + dy * dy);
        }
        d2max
    }

    /// Set wall particle positions and bodies from the wall state.
    fn place_wall_particles(&mut self) {
        let Some(w) = self.walls else { return };
        let n = self.n_mobile;
        for k in 0..self.n_bottom + self.n_top {
            let p = n + k;
            let (offset, y) = if k < self.n_bottom {
                (w.bottom_offset, 0.0)
            } else {
                (w.top_offset, w.top_y)
            };
            self.pos[p].x = self.wall_base_x[k] + offset - self.wall_image[k];
            self.pos[p].y = y;
            self.bodies[p] = body_of(
                self.pos[p],
                self.a[p],
                self.b[p],
                self.params.aspect_ratio == 1.0,
            );
        }
    }

    /// Spring update at the end of a step: ξ_{n+1} = ξ0 + δt (v_t0 + v_t1)/2 (Heun) or
    /// ξ0 + δt v_t0 (Euler), with ξ0 the capped spring of stage 0 and v_t = 0 at a stage where
    /// the pair is not in contact.
    fn commit_springs(&mut self, integrator: Integrator) {
        if self.params.friction <= 0.0 {
            return;
        }
        let start = Instant::now();
        let dt = self.derived.dt;
        let kin = &self.kin;
        let pairs = &self.pairs;
        let s0 = &self.stage[0];
        let s1 = &self.stage[1];
        parallel::for_each_chunk(&mut self.springs, PAIR_CHUNK, |base, springs| {
            for (off, xi) in springs.iter_mut().enumerate() {
                let k = base + off;
                let i = pairs.i[k] as usize;
                let j = pairs.j[k] as usize;
                let o0 = &s0[k];
                let vt0 = if o0.geometry.overlap > 0.0 {
                    slip_rate(o0, &kin[i].vel[0], &kin[j].vel[0])
                } else {
                    0.0
                };
                *xi = match integrator {
                    Integrator::Euler => o0.spring + dt * vt0,
                    Integrator::Heun => {
                        let o1 = &s1[k];
                        let vt1 = if o1.geometry.overlap > 0.0 {
                            slip_rate(o1, &kin[i].vel[1], &kin[j].vel[1])
                        } else {
                            0.0
                        };
                        o0.spring + 0.5 * dt * (vt0 + vt1)
                    }
                };
            }
        });
        self.counters.spring_secs += start.elapsed().as_secs_f64();
    }

    fn commit_warm(&mut self, s: usize) {
        for (w, o) in self.warm.iter_mut().zip(self.stage[s].iter()) {
            *w = o.warm;
        }
    }

    /// Wrap positions into the periodic box, rebuild the pair list and carry the contact
    /// history over to it.
    fn rebuild(&mut self) {
        let start = Instant::now();
        let lx = self.lx;
        for p in &mut self.pos[..self.n_mobile] {
            p.x -= lx * (p.x / lx).floor();
            if p.x >= lx {
                // x was a rounding error below 0.
                p.x = 0.0;
            }
            p.theta -= TAU * (p.theta / TAU).round();
        }
        if let Some(w) = &mut self.walls {
            w.bottom_offset -= lx * (w.bottom_offset / lx).floor();
            w.top_offset -= lx * (w.top_offset / lx).floor();
            for k in 0..self.n_bottom + self.n_top {
                let offset = if k < self.n_bottom {
                    w.bottom_offset
                } else {
                    w.top_offset
                };
                self.wall_image[k] = if self.wall_base_x[k] + offset >= lx {
                    lx
                } else {
                    0.0
                };
            }
        }
        self.place_wall_particles();
        let discs = self.params.aspect_ratio == 1.0;
        for p in 0..self.n_mobile {
            self.bodies[p] = body_of(self.pos[p], self.a[p], self.b[p], discs);
        }
        let x: Vec<f64> = self.pos.iter().map(|p| p.x).collect();
        let y: Vec<f64> = self.pos.iter().map(|p| p.y).collect();
        let old = std::mem::take(&mut self.pairs);
        let mut new = PairList::default();
        self.cells
            .build(&x, &y, &self.a, &self.group, lx, self.params.skin, &mut new);
        // Carry warm starts and springs over by a merge join on (i, j).
        let frictional = self.params.friction > 0.0;
        let mut warm = vec![PairWarmStart::COLD; new.len()];
        let mut springs = if frictional {
            vec![0.0; new.len()]
        } else {
            Vec::new()
        };
        let mut k_old = 0;
        for k in 0..new.len() {
            let key = ((new.i[k] as u64) << 32) | new.j[k] as u64;
            while k_old < old.len() && (((old.i[k_old] as u64) << 32) | old.j[k_old] as u64) < key {
                k_old += 1;
            }
            if k_old < old.len() && (((old.i[k_old] as u64) << 32) | old.j[k_old] as u64) == key {
                warm[k] = self.warm[k_old];
                if frictional && k_old < self.springs.len() {
                    springs[k] = self.springs[k_old];
                }
            }
        }
        self.pairs = new;
        self.warm = warm;
        self.springs = springs;
        self.ref_pos = self.pos.iter().map(|p| (p.x, p.y)).collect();
        self.last_report.max_displacement2 = 0.0;
        self.stage0_current = false;
        self.counters.rebuilds += 1;
        self.counters.rebuild_secs += start.elapsed().as_secs_f64();
    }

    // ----- state -----------------------------------------------------------------------------

    /// The persistent state as plain data.
    pub fn to_state(&self) -> SystemState {
        SystemState {
            params: self.params.clone(),
            lx: self.lx,
            counts: [self.n_mobile, self.n_bottom, self.n_top],
            pos: self.pos.clone(),
            a: self.a.clone(),
            b: self.b.clone(),
            wall_base_x: self.wall_base_x.clone(),
            wall_image: self.wall_image.clone(),
            walls: self.walls,
            drive: self.drive,
            time: self.time,
            steps: self.steps,
            accumulated_strain: self.accumulated_strain,
            pairs: (0..self.pairs.len())
                .map(|k| (self.pairs.i[k], self.pairs.j[k], self.pairs.shift[k]))
                .collect(),
            ref_pos: self.ref_pos.clone(),
            warm: self.warm.clone(),
            springs: self.springs.clone(),
        }
    }

    /// Restore a system from its persistent state; continuing it is bit-identical to continuing
    /// the system it was taken from.
    pub fn from_state(state: SystemState) -> Result<System, CoreError> {
        state.params.validate()?;
        state.drive.drive.validate()?;
        let [n_mobile, n_bottom, n_top] = state.counts;
        let total = n_mobile + n_bottom + n_top;
        let npairs = state.pairs.len();
        let frictional = state.params.friction > 0.0;
        let consistent = state.pos.len() == total
            && state.a.len() == total
            && state.b.len() == total
            && state.wall_base_x.len() == n_bottom + n_top
            && state.wall_image.len() == n_bottom + n_top
            && state.ref_pos.len() == total
            && state.warm.len() == npairs
            && state.springs.len() == if frictional { npairs } else { 0 }
            && state.walls.is_some() == (n_bottom + n_top > 0)
            && state
                .pairs
                .iter()
                .all(|&(i, j, _)| i < j && (j as usize) < total);
        if !consistent {
            return Err(CoreError::Setup(
                "inconsistent state: array lengths or pair indices do not match".into(),
            ));
        }
        let mut group = vec![Group::Mobile; n_mobile];
        group.extend(std::iter::repeat_n(Group::BottomWall, n_bottom));
        group.extend(std::iter::repeat_n(Group::TopWall, n_top));
        let mut pairs = PairList::default();
        for &(i, j, shift) in &state.pairs {
            pairs.i.push(i);
            pairs.j.push(j);
            pairs.shift.push(shift);
        }
        build_incidence(total, &mut pairs);
        let derived = Derived::new(&state.params);
        let discs = state.params.aspect_ratio == 1.0;
        let bodies = (0..total)
            .map(|p| body_of(state.pos[p], state.a[p], state.b[p], discs))
            .collect();
        let mut system = System {
            params: state.params,
            derived,
            lx: state.lx,
            n_mobile,
            n_bottom,
            n_top,
            pos: state.pos,
            a: state.a,
            b: state.b,
            group,
            wall_base_x: state.wall_base_x,
            wall_image: state.wall_image,
            walls: state.walls,
            drive: state.drive,
            time: state.time,
            steps: state.steps,
            accumulated_strain: state.accumulated_strain,
            external_force: None,
            pairs,
            ref_pos: state.ref_pos,
            warm: state.warm,
            springs: state.springs,
            bodies,
            kin: vec![Kinematics::default(); total],
            stage: [Vec::new(), Vec::new()],
            wall_velocity: [WallVelocity::default(); 2],
            walls0: WallState::default(),
            stage0_current: false,
            last_report: PassReport::default(),
            cells: CellList::default(),
            counters: StepCounters::default(),
        };
        // The displacement since the last rebuild decides the next rebuild: recompute it.
        let mut d2 = 0.0_f64;
        for (p, r) in system.pos.iter().zip(system.ref_pos.iter()) {
            d2 = d2.max((p.x - r.0).powi(2) + (p.y - r.1).powi(2));
        }
        system.last_report.max_displacement2 = d2;
        Ok(system)
    }
}

/// The body (shape matrix) of a particle at pose p.
#[inline]
fn body_of(p: Dof, a: f64, b: f64, disc: bool) -> Ellipse {
    if disc {
        Ellipse::with_direction(p.x, p.y, a, b, 1.0, 0.0)
    } else {
        let (sin, cos) = p.theta.sin_cos();
        Ellipse::with_direction(p.x, p.y, a, b, cos, sin)
    }
}

/// Sum the contact forces and torques on particle p over its incident pairs (in pair order).
#[inline]
fn gather(stage: &[PairOut], pairs: &PairList, p: usize) -> (Dof, u32) {
    let mut f = Dof::default();
    let mut contacts = 0;
    for &e in pairs.incident(p) {
        let o = &stage[(e >> 1) as usize];
        if o.geometry.overlap > 0.0 {
            contacts += 1;
            if e & 1 == 0 {
                f.x += o.fx;
                f.y += o.fy;
                f.theta += o.torque_i;
            } else {
                f.x -= o.fx;
                f.y -= o.fy;
                f.theta += o.torque_j;
            }
        }
    }
    (f, contacts)
}

/// Relative tangential velocity at a contact, v_t = [(u_j + ω_j ẑ×(c−r_j)) − (u_i + ω_i ẑ×(c−r_i))]·t
/// with t = n rotated by +90°.
#[inline]
fn slip_rate(o: &PairOut, vi: &Dof, vj: &Dof) -> f64 {
    let g = &o.geometry;
    let (lix, liy) = (g.cx, g.cy);
    let (ljx, ljy) = (g.cx - o.rx, g.cy - o.ry);
    let vix = vi.x - vi.theta * liy;
    let viy = vi.y + vi.theta * lix;
    let vjx = vj.x - vj.theta * ljy;
    let vjy = vj.y + vj.theta * ljx;
    let (tx, ty) = (-g.ny, g.nx);
    (vjx - vix) * tx + (vjy - viy) * ty
}

enum WarmSource<'a> {
    History(&'a [PairWarmStart]),
    Stage(&'a [PairOut]),
}

struct PairContext<'a> {
    bodies: &'a [Ellipse],
    pairs: &'a PairList,
    warm_in: WarmSource<'a>,
    springs: &'a [f64],
    kin: &'a [Kinematics],
    kn: f64,
    kt: f64,
    friction: f64,
    dt: f64,
}

/// The narrow phase of one particle shape.
trait Shape {
    fn contact(
        bi: &Ellipse,
        bj: &Ellipse,
        rx: f64,
        ry: f64,
        warm: PairWarmStart,
    ) -> (PairWarmStart, Option<ContactGeometry>);
}

struct DiscShape;
struct EllipseShape;

impl Shape for DiscShape {
    #[inline]
    fn contact(
        bi: &Ellipse,
        bj: &Ellipse,
        rx: f64,
        ry: f64,
        _warm: PairWarmStart,
    ) -> (PairWarmStart, Option<ContactGeometry>) {
        let g = contact_discs(bi.a, bj.a, rx, ry);
        let warm = PairWarmStart {
            in_contact: g.is_some(),
            ..PairWarmStart::COLD
        };
        (warm, g)
    }
}

impl Shape for EllipseShape {
    #[inline]
    fn contact(
        bi: &Ellipse,
        bj: &Ellipse,
        rx: f64,
        ry: f64,
        warm: PairWarmStart,
    ) -> (PairWarmStart, Option<ContactGeometry>) {
        contact_ellipses(bi, bj, rx, ry, warm)
    }
}

fn run_pairs<S: Shape, const FRICTION: bool>(ctx: &PairContext, out: &mut [PairOut]) -> PassReport {
    parallel::map_reduce_chunks(
        out,
        PAIR_CHUNK,
        |base, chunk| pair_chunk::<S, FRICTION>(ctx, base, chunk),
        PassReport::merge,
    )
    .unwrap_or_default()
}

fn pair_chunk<S: Shape, const FRICTION: bool>(
    ctx: &PairContext,
    base: usize,
    out: &mut [PairOut],
) -> PassReport {
    let mut report = PassReport::default();
    let cap_ratio = ctx.friction * ctx.kn / ctx.kt;
    for (off, o) in out.iter_mut().enumerate() {
        let k = base + off;
        let i = ctx.pairs.i[k] as usize;
        let j = ctx.pairs.j[k] as usize;
        let bi = &ctx.bodies[i];
        let bj = &ctx.bodies[j];
        let rx = bj.x + ctx.pairs.shift[k] - bi.x;
        let ry = bj.y - bi.y;
        let reach = bi.a + bj.a;
        let warm_in = match ctx.warm_in {
            WarmSource::History(w) => w[k],
            WarmSource::Stage(s) => s[k].warm,
        };
        if rx * rx + ry * ry >= reach * reach {
            *o = PairOut {
                rx,
                ry,
                warm: PairWarmStart {
                    in_contact: false,
                    ..warm_in
                },
                ..PairOut::default()
            };
            continue;
        }
        let (warm, geometry) = S::contact(bi, bj, rx, ry, warm_in);
        let Some(g) = geometry else {
            *o = PairOut {
                rx,
                ry,
                warm,
                ..PairOut::default()
            };
            continue;
        };
        report.contacts += 1;
        let fn_mag = ctx.kn * g.overlap;
        let mut fx = fn_mag * g.nx;
        let mut fy = fn_mag * g.ny;
        let mut spring = 0.0;
        if FRICTION {
            // The spring at this stage: ξ_n from the history (stage 0), or the predictor
            // ξ0 + δt v_t0 (stage 1), zero for a contact that is new at this stage.
            let xi = match ctx.warm_in {
                WarmSource::History(_) => ctx.springs[k],
                WarmSource::Stage(s) => {
                    let o0 = &s[k];
                    if o0.geometry.overlap > 0.0 {
                        o0.spring + ctx.dt * slip_rate(o0, &ctx.kin[i].vel[0], &ctx.kin[j].vel[0])
                    } else {
                        0.0
                    }
                }
            };
            // Coulomb: k_t |ξ| ≤ μp k_n δn.
            let cap = cap_ratio * g.overlap;
            spring = xi.clamp(-cap, cap);
            let ft = ctx.kt * spring;
            // t = n rotated by +90°.
            fx -= ft * g.ny;
            fy += ft * g.nx;
        }
        // Torques: (c − r_i) × f on i and (c − r_j) × (−f) on j, with c − r_j = (c − r_i) − r.
        let torque_i = g.cx * fy - g.cy * fx;
        let torque_j = -((g.cx - rx) * fy - (g.cy - ry) * fx);
        let ratio = g.overlap / (bi.b + bj.b);
        if ratio > report.max_overlap_ratio {
            report.max_overlap_ratio = ratio;
        }
        if !(fx.is_finite() && fy.is_finite()) {
            report.nonfinite = true;
        }
        *o = PairOut {
            fx,
            fy,
            torque_i,
            torque_j,
            rx,
            ry,
            geometry: g.into(),
            spring,
            warm,
        };
    }
    report
}

struct ParticleContext<'a> {
    stage: &'a [PairOut],
    pairs: &'a PairList,
    external: Option<&'a [Dof]>,
    a: &'a [f64],
    b: &'a [f64],
    ref_pos: &'a [(f64, f64)],
    shear_rate: f64,
    y_mid: f64,
    vorticity: f64,
    mobility_major: f64,
    mobility_minor: f64,
    c_ma: f64,
    c_mb: f64,
    c_mr: f64,
    dt: f64,
    s: usize,
    advance: Advance,
    discs: bool,
}

impl ParticleContext<'_> {
    /// Overdamped velocities (MODEL.md): u = u_f(y) + [(e eᵀ)/ζ_a + (I − e eᵀ)/ζ_b] F and
    /// ω = [(c_Ma e_x² + c_Mb e_y²) ω_f + τ/(4π η_f a b)]/c_Mr, then the integrator's update.
    fn run(
        &self,
        base: usize,
        pos: &mut [Dof],
        kin: &mut [Kinematics],
        bodies: &mut [Ellipse],
    ) -> PassReport {
        let mut report = PassReport::default();
        let dt = self.dt;
        for off in 0..pos.len() {
            let p = base + off;
            let (mut f, _) = gather(self.stage, self.pairs, p);
            let k = &mut kin[off];
            k.force = f;
            if let Some(ext) = self.external {
                f.x += ext[p].x;
                f.y += ext[p].y;
                f.theta += ext[p].theta;
            }
            let body = &bodies[off];
            let (c, s) = (body.cos, body.sin);
            let ef = c * f.x + s * f.y;
            let dm = self.mobility_major - self.mobility_minor;
            let q = &pos[off];
            let ux = self.shear_rate * (q.y - self.y_mid) + self.mobility_minor * f.x + dm * ef * c;
            let uy = self.mobility_minor * f.y + dm * ef * s;
            let coupling = self.c_ma * c * c + self.c_mb * s * s;
            let omega = (coupling * self.vorticity
                + f.theta / (4.0 * PI * FLUID_VISCOSITY * self.a[p] * self.b[p]))
                / self.c_mr;
            let v = Dof {
                x: ux,
                y: uy,
                theta: omega,
            };
            k.vel[self.s] = v;
            if !(ux.is_finite() && uy.is_finite() && omega.is_finite()) {
                report.nonfinite = true;
            }
            let q = &mut pos[off];
            match self.advance {
                Advance::None => continue,
                Advance::Predictor => {
                    k.pos0 = *q;
                    q.x += dt * v.x;
                    q.y += dt * v.y;
                    q.theta += dt * v.theta;
                }
                Advance::Corrector => {
                    let v0 = k.vel[0];
                    let h = 0.5 * dt;
                    q.x = k.pos0.x + h * (v0.x + v.x);
                    q.y = k.pos0.y + h * (v0.y + v.y);
                    q.theta = k.pos0.theta + h * (v0.theta + v.theta);
                }
                Advance::Euler => {
                    q.x += dt * v.x;
                    q.y += dt * v.y;
                    q.theta += dt * v.theta;
                }
            }
            bodies[off] = body_of(*q, self.a[p], self.b[p], self.discs);
            if matches!(self.advance, Advance::Corrector | Advance::Euler) {
                let (rx, ry) = self.ref_pos[p];
                let d2 = (q.x - rx) * (q.x - rx) + (q.y - ry) * (q.y - ry);
                if d2 > report.max_displacement2 {
                    report.max_displacement2 = d2;
                }
            }
        }
        report
    }
}
