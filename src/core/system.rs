//! The simulated system and its time step (docs/MODEL.md, "Walls and drive", "Fluid and motion").
//!
//! A [`System`] holds N mobile ellipses and, optionally, two rough walls made of rigid rows of
//! wall ellipses: the bottom wall fixed at y = 0, the top wall at y = h overdamped under the
//! imposed pressure, ζ_w ẏ_w = Σ F_y − P L_x with ζ_w = N_w 3π η_f c_fb; the walls move in x at
//! ∓γ̇ h/2, consistent with the fluid u_f(y) = γ̇ (y − y_mid). The domain is periodic in x.
//! Particles are indexed mobile first, then bottom-wall, then top-wall particles.
//!
//! One Heun step:
//! 1. rebuild the pair list if some particle moved more than half the skin;
//! 2. stage 0 at (S_n, t_n): the contact law over the pairs ([`contact_law`]), then the particle
//!    pass ([`motion`]: force gather, overdamped velocities, predictor S* = S_n + δt v0);
//! 3. stage 1 at (S*, t_n + δt): the same with the predicted springs ξ* = ξ0 + δt v_t0, then the
//!    corrector S_{n+1} = S_n + δt (v0 + v1)/2 for positions, angles, the top wall, the wall
//!    offsets and the springs.
//!
//! Evaluations are pure functions of the state: warm starts are read from the state and written
//! to stage buffers, committed only at the end of the step. So an evaluation requested between
//! steps (for a measurement) is reused by the next step and changes nothing: a measured and an
//! unmeasured run are bit-identical, and so is a run saved and reloaded at any step.
//!
//! [`contact_law`]: super::contact_law
//! [`motion`]: super::motion

use super::contact_law::{self, PairPass, SpringInput, StageBuffers};
use super::drive::{Drive, DriveState};
use super::error::CoreError;
use super::geometry::Ellipse;
use super::geometry::broad_phase::{CellList, Group, PairList, build_incidence};
use super::geometry::narrow_phase::PairWarmStart;
use super::motion::{self, Advance, Mobility, ParticlePass, Scratch, body_of};
use super::parallel;
use super::params::{Derived, Integrator, ModelParams};
use super::units::PRESSURE;
use std::f64::consts::TAU;
use std::time::Instant;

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
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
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

/// Step guards (see [`System::set_guards`]); all off by default.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Guards {
    /// Largest allowed δn/(b_i + b_j) of any contact.
    pub max_overlap_ratio: Option<f64>,
    /// Allowed range of the wall gap h.
    pub gap_range: Option<(f64, f64)>,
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

/// 1/(4π η_f a b c_Mr) of every particle (semi-axes `a`, `b`).
fn rotational_mobilities(derived: &Derived, a: &[f64], b: &[f64]) -> Vec<f64> {
    let mobility = Mobility::new(derived);
    a.iter().zip(b).map(|(&a, &b)| mobility.rotational(a, b)).collect()
}

/// Wall-clock time spent in each part of the step, for profiles. They count the work done,
/// including that of a step a guard undid.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepCounters {
    /// Steps taken.
    pub steps: u64,
    /// Pair-list rebuilds.
    pub rebuilds: u64,
    /// Seconds in rebuilds (cell list, sort, history transfer).
    pub rebuild_secs: f64,
    /// Seconds in pair passes (narrow phase and contact law).
    pub pair_secs: f64,
    /// Seconds in particle passes (force gather, velocities, integration, walls).
    pub particle_secs: f64,
    /// Seconds in the tangential-spring commits.
    pub spring_secs: f64,
    /// Pair evaluations.
    pub pair_evaluations: u64,
    /// Pairs found in contact, summed over evaluations.
    pub contact_evaluations: u64,
}

/// Reports of one pass, reduced over thread ranges with order-independent operations.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PassReport {
    /// Contacts found.
    pub contacts: u64,
    /// Largest δn/(b_i + b_j).
    pub max_overlap_ratio: f64,
    /// Largest squared displacement since the last rebuild.
    pub max_displacement2: f64,
    /// Whether a non-finite force or velocity appeared.
    pub nonfinite: bool,
}

impl PassReport {
    /// Combine two chunk reports.
    pub fn merge(a: PassReport, b: PassReport) -> PassReport {
        PassReport {
            contacts: a.contacts + b.contacts,
            max_overlap_ratio: a.max_overlap_ratio.max(b.max_overlap_ratio),
            max_displacement2: a.max_displacement2.max(b.max_displacement2),
            nonfinite: a.nonfinite || b.nonfinite,
        }
    }
}

/// The complete state of a simulation plus its scratch memory.
#[derive(Clone, Debug)]
pub struct System {
    params: ModelParams,
    derived: Derived,
    lx: f64,
    n_mobile: usize,
    n_bottom: usize,
    n_top: usize,
    pose: Vec<Pose>,
    a: Vec<f64>,
    b: Vec<f64>,
    group: Vec<Group>,
    rotational_mobility: Vec<f64>,
    wall_base_x: Vec<f64>,
    wall_image: Vec<f64>,
    walls: Option<WallState>,
    drive: DriveState,
    time: f64,
    steps: u64,
    accumulated_strain: f64,
    external_force: Option<Vec<Dof>>,
    guards: Guards,
    pairs: PairList,
    ref_pos: Vec<(f64, f64)>,
    warm: Vec<PairWarmStart>,
    springs: Vec<f64>,
    // Scratch.
    bodies: Vec<Ellipse>,
    scratch: Vec<Scratch>,
    vel: [Vec<Dof>; 2],
    stage: [StageBuffers; 2],
    wall_velocity: [WallVelocity; 2],
    walls0: WallState,
    stage0_current: bool,
    /// The report of the stage-0 evaluation made by [`System::ensure_evaluated`] (for a
    /// measurement), which the next step reuses instead of evaluating again: its overlaps and
    /// non-finite forces are the step's too.
    stage0_report: PassReport,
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
    /// length `lx`, under `drive`.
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
        let (n_bottom, n_top) = walls.as_ref().map_or((0, 0), |w| (w.bottom.len(), w.top.len()));
        let total = n_mobile + n_bottom + n_top;
        let mut pose = Vec::with_capacity(total);
        let mut a = Vec::with_capacity(total);
        let mut b = Vec::with_capacity(total);
        let mut group = Vec::with_capacity(total);
        for p in particles {
            pose.push(Pose::new(p.x, p.y, p.theta));
            a.push(p.a);
            b.push(p.b);
            group.push(Group::Mobile);
        }
        let mut wall_base_x = Vec::new();
        let mut wall_state = None;
        if let Some(w) = &walls {
            if w.top.is_empty() {
                return Err(CoreError::Setup("the top wall has no particles".into()));
            }
            let rows = [(&w.bottom, Group::BottomWall, 0.0), (&w.top, Group::TopWall, w.gap)];
            for (row, g, y) in rows {
                for k in 0..row.len() {
                    pose.push(Pose::new(row.x[k], y, row.theta[k]));
                    a.push(row.a[k]);
                    b.push(row.b[k]);
                    group.push(g);
                    wall_base_x.push(row.x[k]);
                }
            }
            wall_state = Some(WallState { top_y: w.gap, bottom_offset: 0.0, top_offset: 0.0 });
        }
        for k in 0..total {
            if !(a[k] > 0.0 && b[k] > 0.0 && b[k] <= a[k] && a[k].is_finite()) {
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
            let p = &pose[k];
            if !(p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()) {
                return Err(CoreError::Setup(format!("particle {k} has a non-finite position")));
            }
        }
        let a_max = a.iter().cloned().fold(0.0, f64::max);
        let lx_min = 2.0 * (2.0 * a_max + params.skin);
        if !(lx >= lx_min && lx.is_finite()) {
            return Err(CoreError::Setup(format!(
                "periodic length L_x = {lx} is too short: each pair needs a unique periodic \
                 image, L_x ≥ 2(2 a_max + skin) = {lx_min}"
            )));
        }
        let nw = wall_base_x.len();
        let derived = Derived::new(&params);
        let rotational_mobility = rotational_mobilities(&derived, &a, &b);
        let mut system = System {
            params,
            derived,
            lx,
            n_mobile,
            n_bottom,
            n_top,
            pose,
            a,
            b,
            group,
            rotational_mobility,
            wall_base_x,
            wall_image: vec![0.0; nw],
            walls: wall_state,
            drive: DriveState::new(drive, 0.0),
            time: 0.0,
            steps: 0,
            accumulated_strain: 0.0,
            external_force: None,
            guards: Guards::default(),
            pairs: PairList::default(),
            ref_pos: Vec::new(),
            warm: Vec::new(),
            springs: Vec::new(),
            bodies: vec![Ellipse::default(); total],
            scratch: vec![Scratch::default(); total],
            vel: [vec![Dof::default(); total], vec![Dof::default(); total]],
            stage: [StageBuffers::default(), StageBuffers::default()],
            wall_velocity: [WallVelocity::default(); 2],
            walls0: WallState::default(),
            stage0_current: false,
            stage0_report: PassReport::default(),
            last_report: PassReport::default(),
            cells: CellList::default(),
            counters: StepCounters::default(),
        };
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
        self.pose.len()
    }

    /// Range of bottom-wall particle indices.
    pub fn bottom_wall_range(&self) -> std::ops::Range<usize> {
        self.n_mobile..self.n_mobile + self.n_bottom
    }

    /// Range of top-wall particle indices.
    pub fn top_wall_range(&self) -> std::ops::Range<usize> {
        self.n_mobile + self.n_bottom..self.n_total()
    }

    /// Poses of all particles (x is not wrapped between pair-list rebuilds). For discs the
    /// stored (cos, sin) are not turned between rebuilds (no contact depends on them): read the
    /// current direction through [`System::direction`].
    pub fn positions(&self) -> &[Pose] {
        &self.pose
    }

    /// The current major-axis direction e = (cos θ, sin θ) of particle `i`: the integrated one
    /// for ellipses, re-derived from θ for discs, whose integration skips it.
    pub fn direction(&self, i: usize) -> (f64, f64) {
        let p = &self.pose[i];
        if self.params.aspect_ratio == 1.0 {
            let (sin, cos) = p.theta.sin_cos();
            (cos, sin)
        } else {
            (p.cos, p.sin)
        }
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

    /// Largest δn/(b_i + b_j) over contacts at the last evaluation of the last step.
    pub fn max_overlap_ratio(&self) -> f64 {
        self.last_report.max_overlap_ratio
    }

    // ----- parameters ------------------------------------------------------------------------

    /// Apply constant external forces (and torques in `theta`) to the mobile particles, for
    /// analytic tests; `None` removes them.
    pub fn set_external_force(&mut self, forces: Option<Vec<Dof>>) -> Result<(), CoreError> {
        if let Some(f) = &forces
            && f.len() != self.n_mobile
        {
            return Err(CoreError::Setup(format!(
                "external forces for {} particles, but the system has {}",
                f.len(),
                self.n_mobile
            )));
        }
        self.external_force = forces;
        self.stage0_current = false;
        Ok(())
    }

    /// The one setter for the parameters that may change while running: strain amplitude γ0,
    /// friction μp and viscous number (J or J'). Call it between steps (a viewer does, on every
    /// slider change). The drive keeps its phase, and the contact history is kept: springs are
    /// created (at zero) when friction is switched on, dropped when it is switched off, and
    /// re-capped at the next evaluation otherwise. Invalid values are rejected and leave the
    /// system unchanged.
    pub fn set_live(&mut self, change: LiveChange) -> Result<(), CoreError> {
        let mut drive = self.drive.drive;
        match &mut drive {
            Drive::None => {
                if change.strain_amplitude.is_some() || change.viscous_number.is_some() {
                    return Err(CoreError::Setup("the system has no shear drive to change".into()));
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
            Drive::Oscillatory { strain_amplitude, viscous_number } => {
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

    /// Change stiffness, time step, integrator, skin, wall drag or friction (a preparation
    /// schedule's stages). The contact history is kept.
    pub fn set_params(&mut self, params: ModelParams) -> Result<(), CoreError> {
        params.validate()?;
        if params.aspect_ratio != self.params.aspect_ratio {
            return Err(CoreError::Setup("the aspect ratio of a system cannot change".into()));
        }
        let live = LiveChange { friction: Some(params.friction), ..Default::default() };
        let skin_changed = params.skin != self.params.skin;
        let friction = self.params.friction;
        self.params = ModelParams { friction, ..params };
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

    /// Evaluate contact forces and velocities at the current state if not already done; the
    /// next step reuses them.
    pub fn ensure_evaluated(&mut self) {
        if !self.stage0_current {
            self.stage0_report = self.evaluate_stage(0, Advance::None);
            self.stage0_current = true;
        }
    }

    /// Contacts at the current state (evaluates if needed).
    pub fn contacts(&mut self) -> impl Iterator<Item = ContactView> + '_ {
        self.ensure_evaluated();
        let (pairs, pose, stage) = (&self.pairs, &self.pose, &self.stage[0]);
        (0..pairs.len()).filter(|&k| stage.warm[k].in_contact()).map(move |k| {
            let i = pairs.i[k] as usize;
            let j = pairs.j[k] as usize;
            let (c, f) = (&stage.contact[k], &stage.force[k]);
            ContactView {
                i,
                j,
                force: (f.fx, f.fy),
                r: (c.rx, c.ry),
                point: (pose[i].x + c.cx, pose[i].y + c.cy),
                normal: (c.nx, c.ny),
                overlap: c.overlap,
                spring: c.spring,
            }
        })
    }

    /// Summed contact force and torque (F_x, F_y, τ) on each particle at the current state.
    pub fn contact_forces(&mut self) -> Vec<Dof> {
        self.ensure_evaluated();
        self.scratch.iter().map(|k| k.force).collect()
    }

    /// Velocities (u_x, u_y, ω) of all particles at the current state.
    pub fn velocities(&mut self) -> &[Dof] {
        self.ensure_evaluated();
        &self.vel[0]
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
                (fx + self.scratch[p].force.x, fy + self.scratch[p].force.y)
            })
        };
        (sum(self.bottom_wall_range()), sum(self.top_wall_range()))
    }

    // ----- stepping --------------------------------------------------------------------------

    /// Advance one time step. If the step produced a non-finite value or tripped a guard (see
    /// [`System::set_guards`]), it is undone — the system stays at the state the step started
    /// from, which is finite — and the error names the step, the particle or pair, and the
    /// quantity. The overlap guard sees the overlaps of every force evaluation of the step, the
    /// first of which is the start state itself: a trip there means the start state (reached by
    /// the previous step, whose own start is not kept) is the first one beyond the limit.
    pub fn step(&mut self) -> Result<(), CoreError> {
        if self.needs_rebuild() {
            self.rebuild();
        }
        let dt = self.derived.dt;
        let t0 = self.time;
        let walls_before = self.walls;
        let last = self.params.integrator.stages() - 1;
        let mut report = match self.params.integrator {
            Integrator::Euler => {
                let mut r = if self.stage0_current {
                    PassReport::merge(self.stage0_report, self.particle_pass(0, Advance::Euler))
                } else {
                    self.evaluate_stage(0, Advance::Euler)
                };
                r.max_displacement2 = r.max_displacement2.max(self.advance_walls(Advance::Euler));
                r
            }
            Integrator::Heun => {
                let r0 = if self.stage0_current {
                    PassReport::merge(self.stage0_report, self.particle_pass(0, Advance::Predictor))
                } else {
                    self.evaluate_stage(0, Advance::Predictor)
                };
                self.advance_walls(Advance::Predictor);
                self.time = t0 + dt;
                let mut r = self.evaluate_stage(1, Advance::Corrector);
                let wall_d2 = self.advance_walls(Advance::Corrector);
                r.max_displacement2 = r.max_displacement2.max(wall_d2);
                r.nonfinite |= r0.nonfinite;
                r.max_overlap_ratio = r.max_overlap_ratio.max(r0.max_overlap_ratio);
                r
            }
        };
        if !self.walls.is_none_or(|w| w.top_y.is_finite()) {
            report.nonfinite = true;
        }
        if let Some(problem) = self.check_step(&report, last) {
            self.rollback(t0, walls_before);
            return Err(CoreError::Numerical(format!(
                "step {} (t = {t0:.6e}): {problem}",
                self.steps + 1
            )));
        }
        self.commit_springs(self.params.integrator);
        // The last stage's warm starts become the state's (the old ones are overwritten at the
        // next evaluation).
        std::mem::swap(&mut self.warm, &mut self.stage[last].warm);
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
        Ok(())
    }

    /// Guards against physically impossible steps (off by default). The step that trips one is
    /// undone and reported.
    pub fn set_guards(&mut self, guards: Guards) -> Result<(), CoreError> {
        if let Some(m) = guards.max_overlap_ratio
            && !(m > 0.0 && m.is_finite())
        {
            return Err(CoreError::Parameter { field: "max_overlap", value: m, allowed: "> 0" });
        }
        if let Some((lo, hi)) = guards.gap_range
            && !(lo >= 0.0 && hi > lo)
        {
            return Err(CoreError::Setup(format!("wall gap range [{lo}, {hi}] is empty")));
        }
        self.guards = guards;
        Ok(())
    }

    /// The guards in force.
    pub fn guards(&self) -> Guards {
        self.guards
    }

    /// What is wrong with the step just computed, if anything (the stage buffers and scratch
    /// still hold its values).
    fn check_step(&self, report: &PassReport, last: usize) -> Option<String> {
        let n = self.n_mobile;
        if report.nonfinite {
            for p in 0..n {
                let q = &self.pose[p];
                if !(q.x.is_finite() && q.y.is_finite() && q.theta.is_finite()) {
                    return Some(format!("particle {p}: non-finite position"));
                }
                let f = &self.scratch[p].force;
                if !(f.x.is_finite() && f.y.is_finite() && f.theta.is_finite()) {
                    return Some(format!("particle {p}: non-finite contact force or torque"));
                }
                for v in &self.vel {
                    if !(v[p].x.is_finite() && v[p].y.is_finite() && v[p].theta.is_finite()) {
                        return Some(format!("particle {p}: non-finite velocity"));
                    }
                }
            }
            if self.walls.is_some_and(|w| !w.top_y.is_finite()) {
                return Some("top wall: non-finite position".into());
            }
            return Some("non-finite contact force".into());
        }
        if let Some(limit) = self.guards.max_overlap_ratio
            && report.max_overlap_ratio > limit
        {
            // The pair, in whichever evaluation of the step it tripped.
            let mut worst = (0.0, 0, 0);
            for stage in &self.stage[..=last] {
                for k in 0..self.pairs.len() {
                    if stage.warm[k].in_contact() {
                        let (i, j) = (self.pairs.i[k] as usize, self.pairs.j[k] as usize);
                        let r = stage.contact[k].overlap / (self.b[i] + self.b[j]);
                        if r > worst.0 {
                            worst = (r, i, j);
                        }
                    }
                }
            }
            let (r, i, j) = worst;
            let r = r.max(report.max_overlap_ratio);
            return Some(format!(
                "particles {i} and {j} overlap by δn/d = {r:.4} (d = b_i + b_j), above the limit {limit}"
            ));
        }
        if let (Some((lo, hi)), Some(w)) = (self.guards.gap_range, self.walls)
            && !(lo..=hi).contains(&w.top_y)
        {
            return Some(format!(
                "the top wall ran away: gap h = {:.6e}, outside the allowed [{lo:.4e}, {hi:.4e}]",
                w.top_y
            ));
        }
        None
    }

    /// Undo the step that started at time `t0`: poses from the start-of-step copies, walls, time.
    fn rollback(&mut self, t0: f64, walls: Option<WallState>) {
        let n = self.n_mobile;
        for p in 0..n {
            self.pose[p] = self.scratch[p].pose0;
            self.bodies[p] = body_of(&self.pose[p], self.a[p], self.b[p]);
        }
        self.walls = walls;
        self.place_wall_particles();
        self.time = t0;
        self.stage0_current = false;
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

    /// Evaluate one stage: the contact law, then the particle pass.
    fn evaluate_stage(&mut self, s: usize, advance: Advance) -> PassReport {
        let start = Instant::now();
        let frictional = self.params.friction > 0.0;
        let (stage0, stage1) = self.stage.split_at_mut(1);
        let (out, warm_in, springs) = if s == 0 {
            let springs =
                if frictional { SpringInput::State(&self.springs) } else { SpringInput::None };
            (&mut stage0[0], &self.warm[..], springs)
        } else {
            let springs = if frictional {
                SpringInput::Predicted {
                    stage0: &stage0[0],
                    velocity: &self.vel[0],
                    dt: self.derived.dt,
                }
            } else {
                SpringInput::None
            };
            (&mut stage1[0], &stage0[0].warm[..], springs)
        };
        let pass = PairPass {
            bodies: &self.bodies,
            pairs: &self.pairs,
            warm_in,
            springs,
            normal_stiffness: self.derived.normal_stiffness,
            tangential_stiffness: self.derived.tangential_stiffness,
            friction: self.params.friction,
        };
        let pair_report = pass.run(self.params.aspect_ratio == 1.0, out);
        self.counters.pair_secs += start.elapsed().as_secs_f64();
        self.counters.pair_evaluations += self.pairs.len() as u64;
        self.counters.contact_evaluations += pair_report.contacts;
        let particle_report = self.particle_pass(s, advance);
        PassReport::merge(pair_report, particle_report)
    }

    /// Gather forces, compute velocities and advance the mobile particles; then the walls'
    /// forces and velocities.
    fn particle_pass(&mut self, s: usize, advance: Advance) -> PassReport {
        let start = Instant::now();
        let rate = self.drive.shear_rate(self.time);
        let y_mid = self.walls.map_or(0.0, |w| 0.5 * w.top_y);
        let n = self.n_mobile;
        let (vel0, vel1) = self.vel.split_at_mut(1);
        let (vel_out, vel0): (&mut [Dof], &[Dof]) =
            if s == 0 { (&mut vel0[0][..n], &[]) } else { (&mut vel1[0][..n], &vel0[0][..]) };
        let pass = ParticlePass {
            force: &self.stage[s].force,
            pairs: &self.pairs,
            external: self.external_force.as_deref(),
            a: &self.a,
            rotational_mobility: &self.rotational_mobility,
            ref_pos: &self.ref_pos,
            shear_rate: rate,
            y_mid,
            mobility: Mobility::new(&self.derived),
            dt: self.derived.dt,
            advance,
            vel0,
            discs: self.params.aspect_ratio == 1.0,
        };
        let report = parallel::map_reduce4(
            &mut self.pose[..n],
            &mut self.scratch[..n],
            vel_out,
            &mut self.bodies[..n],
            |base, pose, scratch, vel, bodies| pass.run(base, pose, scratch, vel, bodies),
            PassReport::merge,
        )
        .unwrap_or_default();
        // Wall particles: their contact forces (the top wall's F_y drives it) and velocities.
        for p in n..self.n_total() {
            self.scratch[p].force = motion::gather(&self.stage[s].force, &self.pairs, p);
        }
        if let Some(w) = self.walls {
            let top = self.top_wall_range();
            let fy: f64 = top.clone().map(|p| self.scratch[p].force.y).sum();
            let zeta =
                self.n_top as f64 * self.derived.drag.drag_minor() * self.params.wall_drag_scale;
            let h = w.top_y;
            let v = WallVelocity {
                top_vy: (fy - PRESSURE * self.lx) / zeta,
                bottom_vx: -0.5 * rate * h,
                top_vx: 0.5 * rate * h,
            };
            self.wall_velocity[s] = v;
            for p in self.bottom_wall_range() {
                self.vel[s][p] = Dof { x: v.bottom_vx, y: 0.0, theta: 0.0 };
            }
            for p in top {
                self.vel[s][p] = Dof { x: v.top_vx, y: v.top_vy, theta: 0.0 };
            }
        }
        self.counters.particle_secs += start.elapsed().as_secs_f64();
        report
    }

    /// Advance the wall state with the stage velocities and move the wall particles; returns
    /// the largest squared displacement of a wall particle since the last rebuild.
    fn advance_walls(&mut self, advance: Advance) -> f64 {
        let Some(mut w) = self.walls else { return 0.0 };
        let dt = self.derived.dt;
        let v0 = self.wall_velocity[0];
        match advance {
            Advance::None => return 0.0,
            Advance::Predictor | Advance::Euler => {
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
        }
        self.walls = Some(w);
        self.place_wall_particles();
        let mut d2max = 0.0_f64;
        for p in self.n_mobile..self.n_total() {
            let (rx, ry) = self.ref_pos[p];
            let (dx, dy) = (self.pose[p].x - rx, self.pose[p].y - ry);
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
            let (offset, y) =
                if k < self.n_bottom { (w.bottom_offset, 0.0) } else { (w.top_offset, w.top_y) };
            self.pose[p].x = self.wall_base_x[k] + offset - self.wall_image[k];
            self.pose[p].y = y;
            self.bodies[p] = body_of(&self.pose[p], self.a[p], self.b[p]);
        }
    }

    fn commit_springs(&mut self, integrator: Integrator) {
        if self.params.friction <= 0.0 {
            return;
        }
        let start = Instant::now();
        let stage1 = match integrator {
            Integrator::Heun => Some((&self.stage[1], &self.vel[1][..])),
            Integrator::Euler => None,
        };
        contact_law::commit_springs(
            &mut self.springs,
            &self.pairs,
            &self.stage[0],
            &self.vel[0],
            stage1,
            self.derived.dt,
        );
        self.counters.spring_secs += start.elapsed().as_secs_f64();
    }

    /// Wrap positions and angles, re-derive the directions, rebuild the pair list and carry the
    /// contact history over to it.
    fn rebuild(&mut self) {
        let start = Instant::now();
        let lx = self.lx;
        for p in &mut self.pose[..self.n_mobile] {
            p.x -= lx * (p.x / lx).floor();
            if p.x >= lx {
                // x was a rounding error below 0.
                p.x = 0.0;
            }
            p.theta -= TAU * (p.theta / TAU).round();
            let (sin, cos) = p.theta.sin_cos();
            (p.cos, p.sin) = (cos, sin);
        }
        if let Some(w) = &mut self.walls {
            w.bottom_offset -= lx * (w.bottom_offset / lx).floor();
            w.top_offset -= lx * (w.top_offset / lx).floor();
            for k in 0..self.n_bottom + self.n_top {
                let offset = if k < self.n_bottom { w.bottom_offset } else { w.top_offset };
                self.wall_image[k] = if self.wall_base_x[k] + offset >= lx { lx } else { 0.0 };
            }
        }
        self.place_wall_particles();
        for p in 0..self.n_mobile {
            self.bodies[p] = body_of(&self.pose[p], self.a[p], self.b[p]);
        }
        let x: Vec<f64> = self.pose.iter().map(|p| p.x).collect();
        let y: Vec<f64> = self.pose.iter().map(|p| p.y).collect();
        let old = std::mem::take(&mut self.pairs);
        let mut new = PairList::default();
        self.cells.build(&x, &y, &self.a, &self.group, lx, self.params.skin, &mut new);
        // Carry warm starts and springs over by a merge join on (i, j).
        let frictional = self.params.friction > 0.0;
        let mut warm = vec![PairWarmStart::COLD; new.len()];
        let mut springs = if frictional { vec![0.0; new.len()] } else { Vec::new() };
        let key = |l: &PairList, k: usize| ((l.i[k] as u64) << 32) | l.j[k] as u64;
        let mut k_old = 0;
        for k in 0..new.len() {
            let target = key(&new, k);
            while k_old < old.len() && key(&old, k_old) < target {
                k_old += 1;
            }
            if k_old < old.len() && key(&old, k_old) == target {
                warm[k] = self.warm[k_old];
                if frictional {
                    springs[k] = self.springs[k_old];
                }
            }
        }
        self.pairs = new;
        self.warm = warm;
        self.springs = springs;
        self.ref_pos = self.pose.iter().map(|p| (p.x, p.y)).collect();
        self.last_report.max_displacement2 = 0.0;
        self.stage0_current = false;
        self.counters.rebuilds += 1;
        self.counters.rebuild_secs += start.elapsed().as_secs_f64();
    }

    // ----- state -----------------------------------------------------------------------------

    /// The persistent state as plain data.
    pub fn to_state(&self) -> SystemState {
        let pairs = &self.pairs;
        SystemState {
            params: self.params.clone(),
            lx: self.lx,
            counts: [self.n_mobile, self.n_bottom, self.n_top],
            pose: self.pose.clone(),
            a: self.a.clone(),
            b: self.b.clone(),
            wall_base_x: self.wall_base_x.clone(),
            wall_image: self.wall_image.clone(),
            walls: self.walls,
            drive: self.drive,
            time: self.time,
            steps: self.steps,
            accumulated_strain: self.accumulated_strain,
            pairs: (0..pairs.len()).map(|k| (pairs.i[k], pairs.j[k], pairs.shift[k])).collect(),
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
        let consistent = state.pose.len() == total
            && state.a.len() == total
            && state.b.len() == total
            && state.wall_base_x.len() == n_bottom + n_top
            && state.wall_image.len() == n_bottom + n_top
            && state.ref_pos.len() == total
            && state.warm.len() == npairs
            && state.springs.len() == if frictional { npairs } else { 0 }
            && state.walls.is_some() == (n_bottom + n_top > 0)
            && state.pairs.iter().all(|&(i, j, _)| i < j && (j as usize) < total);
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
        let bodies = (0..total).map(|p| body_of(&state.pose[p], state.a[p], state.b[p])).collect();
        let derived = Derived::new(&state.params);
        let rotational_mobility = rotational_mobilities(&derived, &state.a, &state.b);
        // The displacement since the last rebuild decides the next rebuild.
        let mut d2 = 0.0_f64;
        for (p, r) in state.pose.iter().zip(state.ref_pos.iter()) {
            d2 = d2.max((p.x - r.0).powi(2) + (p.y - r.1).powi(2));
        }
        Ok(System {
            derived,
            params: state.params,
            lx: state.lx,
            n_mobile,
            n_bottom,
            n_top,
            pose: state.pose,
            a: state.a,
            b: state.b,
            group,
            rotational_mobility,
            wall_base_x: state.wall_base_x,
            wall_image: state.wall_image,
            walls: state.walls,
            drive: state.drive,
            time: state.time,
            steps: state.steps,
            accumulated_strain: state.accumulated_strain,
            external_force: None,
            guards: Guards::default(),
            pairs,
            ref_pos: state.ref_pos,
            warm: state.warm,
            springs: state.springs,
            bodies,
            scratch: vec![Scratch::default(); total],
            vel: [vec![Dof::default(); total], vec![Dof::default(); total]],
            stage: [StageBuffers::default(), StageBuffers::default()],
            wall_velocity: [WallVelocity::default(); 2],
            walls0: WallState::default(),
            stage0_current: false,
            stage0_report: PassReport::default(),
            last_report: PassReport { max_displacement2: d2, ..PassReport::default() },
            cells: CellList::default(),
            counters: StepCounters::default(),
        })
    }
}
