//! The simulated system (docs/MODEL.md, "Walls and drive", "Fluid and motion"): construction,
//! reading and the setters. The step is in [`pipeline`], its checks in
//! [`guards`](super::guards), the read-only view measurements take in
//! [`evaluated`](super::evaluated), the plain state types in [`state`](super::state).
//!
//! A [`System`] holds N mobile ellipses and, optionally, two rough walls made of rigid rows of
//! wall ellipses: the bottom wall fixed at y = 0, the top wall at y = h overdamped under the
//! imposed pressure, ζ_w ẏ_w = Σ F_y − P L_x with ζ_w = N_w 3π η_f c_fb; the walls move in x at
//! ∓γ̇ h/2, consistent with the fluid u_f(y) = γ̇ (y − y_mid). The domain is periodic in x.
//! Particles are indexed mobile first, then bottom-wall, then top-wall particles.

use super::drive::{Drive, DriveState};
use super::error::CoreError;
use super::geometry::Ellipse;
use super::geometry::broad_phase::{Group, PairList, build_incidence};
use super::guards::{Guards, PassReport};
use super::model::Model;
use super::motion::{self, Mobility, body_of};
use super::params::{Derived, DragLaw, ModelParams};
use super::pipeline::{self, StepBuffers, StepCounters};
use super::state::{Dof, LiveChange, Particle, Pose, SystemState, WallState, WallsSpec};
use std::ops::Range;

/// The drag law's per-particle mobilities: 1/(4π η_f a b c_Mr) over the torque factor, the
/// factor 1/(force factor) on each printed translational mobility, and the top wall's drag in
/// units of one printed particle drag 3π η_f c_fb (the sum of its particles' force factors: N_w
/// as printed). `top` indexes the top wall's particles.
struct DragScales {
    rotational_mobility: Vec<f64>,
    translational_scale: Vec<f64>,
    top_wall_drag: f64,
}

impl DragScales {
    fn new(derived: &Derived, law: DragLaw, a: &[f64], b: &[f64], top: Range<usize>) -> Self {
        let mobility = Mobility::new(derived);
        let ab = || a.iter().zip(b).map(|(&a, &b)| (a, b));
        DragScales {
            rotational_mobility: ab()
                .map(|(a, b)| mobility.rotational(a, b) / law.torque_factor(a, b))
                .collect(),
            translational_scale: ab().map(|(a, b)| 1.0 / law.force_factor(a, b)).collect(),
            top_wall_drag: ab()
                .skip(top.start)
                .take(top.len())
                .map(|(a, b)| law.force_factor(a, b))
                .sum(),
        }
    }
}

/// A simulation: its live state ([`Model`]) and the step pipeline's scratch memory.
#[derive(Clone, Debug)]
pub struct System {
    pub(super) model: Model,
    pub(super) buf: StepBuffers,
    pub(super) counters: StepCounters,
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
        let law = params.drag_law;
        let DragScales { rotational_mobility, translational_scale, top_wall_drag } =
            DragScales::new(&derived, law, &a, &b, n_mobile + n_bottom..a.len());
        let mut system = System {
            model: Model {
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
                translational_scale,
                top_wall_drag,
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
                ref_theta: Vec::new(),
                warm: Vec::new(),
                springs: Vec::new(),
            },
            buf: StepBuffers::new(vec![Ellipse::default(); total]),
            counters: StepCounters::default(),
        };
        pipeline::rebuild(&mut system.model, &mut system.buf, &mut system.counters);
        Ok(system)
    }

    // ----- accessors -------------------------------------------------------------------------

    /// Model parameters.
    pub fn params(&self) -> &ModelParams {
        &self.model.params
    }

    /// Derived quantities (k_n, t0, δt, mobilities).
    pub fn derived(&self) -> &Derived {
        &self.model.derived
    }

    /// f̄, the mean over the mobile particles of the drag law's factor on the printed
    /// translational drag (exactly 1 as printed; ≈ 2α = 6 for `chwang-wu-minor-axis` at α = 3): a
    /// contact relaxes in f̄ t0 rather than t0, so times meant as "a number of relaxation times"
    /// scale with it.
    pub fn mean_drag_factor(&self) -> f64 {
        let scale = &self.model.translational_scale[..self.model.n_mobile];
        if scale.is_empty() {
            return 1.0;
        }
        scale.iter().map(|s| 1.0 / s).sum::<f64>() / scale.len() as f64
    }

    /// Periodic length L_x.
    pub fn lx(&self) -> f64 {
        self.model.lx
    }

    /// Number of mobile particles N.
    pub fn n_mobile(&self) -> usize {
        self.model.n_mobile
    }

    /// Number of particles including walls.
    pub fn n_total(&self) -> usize {
        self.model.n_total()
    }

    /// Range of bottom-wall particle indices.
    pub fn bottom_wall_range(&self) -> std::ops::Range<usize> {
        self.model.bottom_wall_range()
    }

    /// Range of top-wall particle indices.
    pub fn top_wall_range(&self) -> std::ops::Range<usize> {
        self.model.top_wall_range()
    }

    /// Poses of all particles (x is not wrapped between pair-list rebuilds). For discs the
    /// stored (cos, sin) are not turned between rebuilds (no contact depends on them): read the
    /// current direction through [`System::direction`].
    pub fn positions(&self) -> &[Pose] {
        &self.model.pose
    }

    /// The current major-axis direction e = (cos θ, sin θ) of particle `i`: the integrated one
    /// for ellipses, re-derived from θ for discs, whose integration skips it.
    pub fn direction(&self, i: usize) -> (f64, f64) {
        let p = &self.model.pose[i];
        if self.model.params.discs() {
            let (sin, cos) = p.theta.sin_cos();
            (cos, sin)
        } else {
            (p.cos, p.sin)
        }
    }

    /// Major semi-axes.
    pub fn major_semi_axes(&self) -> &[f64] {
        &self.model.a
    }

    /// Minor semi-axes.
    pub fn minor_semi_axes(&self) -> &[f64] {
        &self.model.b
    }

    /// Group of each particle.
    pub fn groups(&self) -> &[Group] {
        &self.model.group
    }

    /// Wall state, if the system has walls.
    pub fn walls(&self) -> Option<WallState> {
        self.model.walls
    }

    /// Gap h between the wall lines (None without walls).
    pub fn wall_gap(&self) -> Option<f64> {
        self.model.walls.map(|w| w.top_y)
    }

    /// The drive and its phase.
    pub fn drive(&self) -> &DriveState {
        &self.model.drive
    }

    /// Time t.
    pub fn time(&self) -> f64 {
        self.model.time
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.model.steps
    }

    /// Accumulated strain γ_acc = ∫|γ̇| dt.
    pub fn accumulated_strain(&self) -> f64 {
        self.model.accumulated_strain
    }

    /// Current shear rate γ̇(t).
    pub fn shear_rate(&self) -> f64 {
        self.model.drive.shear_rate(self.model.time)
    }

    /// Current imposed strain γ(t).
    pub fn strain(&self) -> f64 {
        self.model.drive.strain(self.model.time)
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
        self.model.pairs.len()
    }

    /// Largest δn/(b_i + b_j) over contacts at the last evaluation of the last step.
    pub fn max_overlap_ratio(&self) -> f64 {
        self.buf.last_report.max_overlap_ratio
    }

    // ----- parameters ------------------------------------------------------------------------

    /// Apply constant external forces (and torques in `theta`) to the mobile particles, for
    /// analytic tests; `None` removes them.
    pub fn set_external_force(&mut self, forces: Option<Vec<Dof>>) -> Result<(), CoreError> {
        if let Some(f) = &forces
            && f.len() != self.model.n_mobile
        {
            return Err(CoreError::Setup(format!(
                "external forces for {} particles, but the system has {}",
                f.len(),
                self.model.n_mobile
            )));
        }
        self.model.external_force = forces;
        self.buf.stage0_current = false;
        Ok(())
    }

    /// The one setter for the parameters that may change while running: strain amplitude γ0,
    /// friction μp and viscous number (J or J'). Call it between steps (a viewer does, on every
    /// slider change). The drive keeps its phase, and the contact history is kept: springs are
    /// created (at zero) when friction is switched on, dropped when it is switched off, and
    /// re-capped at the next evaluation otherwise. Invalid values are rejected and leave the
    /// system unchanged.
    pub fn set_live(&mut self, change: LiveChange) -> Result<(), CoreError> {
        let mut drive = self.model.drive.drive;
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
        let mut params = self.model.params.clone();
        if let Some(mu) = change.friction {
            params.friction = mu;
        }
        params.validate()?;
        if drive != self.model.drive.drive {
            self.model.drive.change(drive, self.model.time);
        }
        let was_frictional = self.model.params.friction > 0.0;
        self.model.params = params;
        let frictional = self.model.params.friction > 0.0;
        if frictional && !was_frictional {
            self.model.springs = vec![0.0; self.model.pairs.len()];
        } else if !frictional {
            self.model.springs = Vec::new();
        }
        self.buf.stage0_current = false;
        Ok(())
    }

    /// Replace the drive (a new protocol stage, e.g. stop shearing after a pre-shear); the phase
    /// and the strain restart from zero at the current time.
    pub fn set_drive(&mut self, drive: Drive) -> Result<(), CoreError> {
        drive.validate()?;
        self.model.drive = DriveState::new(drive, self.model.time);
        self.buf.stage0_current = false;
        Ok(())
    }

    /// Change stiffness, time step, integrator, skin, wall drag or friction (a preparation
    /// schedule's stages). The contact history is kept.
    pub fn set_params(&mut self, params: ModelParams) -> Result<(), CoreError> {
        params.validate()?;
        if params.aspect_ratio != self.model.params.aspect_ratio {
            return Err(CoreError::Setup("the aspect ratio of a system cannot change".into()));
        }
        if params.drag_law != self.model.params.drag_law {
            return Err(CoreError::Setup("the drag law of a system cannot change".into()));
        }
        if params.fluid_rotation != self.model.params.fluid_rotation {
            return Err(CoreError::Setup("the fluid rotation of a system cannot change".into()));
        }
        let live = LiveChange { friction: Some(params.friction), ..Default::default() };
        let skin_changed = params.skin != self.model.params.skin;
        let friction = self.model.params.friction;
        self.model.params = ModelParams { friction, ..params };
        self.model.derived = Derived::new(&self.model.params);
        self.set_live(live)?;
        if skin_changed {
            pipeline::rebuild(&mut self.model, &mut self.buf, &mut self.counters);
        }
        Ok(())
    }

    /// Reset time, step count, accumulated strain and drive phase to zero (the start of a run
    /// after a preparation).
    pub fn reset_clock(&mut self) {
        self.model.time = 0.0;
        self.model.steps = 0;
        self.model.accumulated_strain = 0.0;
        self.model.drive = DriveState::new(self.model.drive.drive, 0.0);
        self.buf.stage0_current = false;
    }

    // ----- stepping --------------------------------------------------------------------------

    /// Advance one time step (docs: [`pipeline`]). If the step produced a
    /// non-finite value or tripped a guard (see [`System::set_guards`]), it is undone — the
    /// system stays at the state the step started from, which is finite — and the error
    /// ([`StepFailure`](super::StepFailure)) names the step, the particle or pair, and the
    /// quantity. The overlap guard sees the overlaps of every force evaluation of the step, the
    /// first of which is the start state itself: a trip there means the start state (reached by
    /// the previous step, whose own start is not kept) is the first one beyond the limit.
    pub fn step(&mut self) -> Result<(), CoreError> {
        pipeline::step(&mut self.model, &mut self.buf, &mut self.counters)
    }

    /// Run `n` steps.
    pub fn run(&mut self, n: u64) -> Result<(), CoreError> {
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }

    /// Guards against physically impossible steps (off by default). The step that trips one is
    /// undone and reported.
    pub fn set_guards(&mut self, guards: Guards) -> Result<(), CoreError> {
        guards.validate()?;
        self.model.guards = guards;
        Ok(())
    }

    /// The guards in force.
    pub fn guards(&self) -> Guards {
        self.model.guards
    }

    // ----- state -----------------------------------------------------------------------------

    /// The persistent state as plain data.
    pub fn to_state(&self) -> SystemState {
        let pairs = &self.model.pairs;
        SystemState {
            params: self.model.params.clone(),
            lx: self.model.lx,
            counts: [self.model.n_mobile, self.model.n_bottom, self.model.n_top],
            pose: self.model.pose.clone(),
            a: self.model.a.clone(),
            b: self.model.b.clone(),
            wall_base_x: self.model.wall_base_x.clone(),
            wall_image: self.model.wall_image.clone(),
            walls: self.model.walls,
            drive: self.model.drive,
            time: self.model.time,
            steps: self.model.steps,
            accumulated_strain: self.model.accumulated_strain,
            pairs: (0..pairs.len()).map(|k| (pairs.i[k], pairs.j[k], pairs.shift[k])).collect(),
            ref_pos: self.model.ref_pos.clone(),
            ref_theta: self.model.ref_theta.clone(),
            warm: self.model.warm.clone(),
            springs: self.model.springs.clone(),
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
            && state.ref_theta.len() == total
            && state.warm.len() == npairs
            && state.springs.len() == if frictional { npairs } else { 0 }
            && state.walls.is_some() == (n_bottom + n_top > 0)
            && state.pairs.iter().all(|&(i, j, _)| i < j && (j as usize) < total)
            // The force gather reads each particle's pairs (p, ·) as one run of the list.
            && state.pairs.windows(2).all(|w| (w[0].0, w[0].1) < (w[1].0, w[1].1));
        if !consistent {
            return Err(CoreError::Setup(
                "inconsistent state: array lengths or pair indices do not match, or the pairs \
                 are not sorted by (i, j)"
                    .into(),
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
        let law = state.params.drag_law;
        let discs = state.params.discs();
        let DragScales { rotational_mobility, translational_scale, top_wall_drag } =
            DragScales::new(&derived, law, &state.a, &state.b, n_mobile + n_bottom..state.a.len());
        // The displacement since the last rebuild decides the next rebuild.
        let mut d2 = 0.0_f64;
        for (k, (p, r)) in state.pose.iter().zip(state.ref_pos.iter()).enumerate() {
            let moved = (p.x - r.0).powi(2) + (p.y - r.1).powi(2);
            let turned = (p.theta - state.ref_theta[k]).abs();
            d2 = d2.max(motion::boundary_displacement2(moved, turned, state.a[k], discs));
        }
        Ok(System {
            model: Model {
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
                translational_scale,
                top_wall_drag,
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
                ref_theta: state.ref_theta,
                warm: state.warm,
                springs: state.springs,
            },
            buf: StepBuffers {
                last_report: PassReport { max_displacement2: d2, ..PassReport::default() },
                ..StepBuffers::new(bodies)
            },
            counters: StepCounters::default(),
        })
    }
}
