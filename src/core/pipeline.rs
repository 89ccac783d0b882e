//! The step pipeline: one Heun (or Euler) step of a [`System`](super::System) and the scratch
//! buffers it owns ([`StepBuffers`]). One step:
//! 1. rebuild the pair list if some particle's boundary may have moved more than half the skin
//!    ([`rebuild`]);
//! 2. stage 0 at (S_n, t_n): the contact law over the pairs ([`contact_law`]), then the particle
//!    pass ([`motion`]: force gather, overdamped velocities, predictor S* = S_n + δt v0), then the
//!    walls;
//! 3. stage 1 at (S*, t_n + δt): the same with the predicted springs ξ* = ξ0 + δt v_t0, then the
//!    corrector S_{n+1} = S_n + δt (v0 + v1)/2 for positions, angles, the top wall, the wall
//!    offsets and the springs;
//! 4. the guards' check ([`guards`](super::guards)): a failed step is rolled back; otherwise the
//!    springs and warm starts are committed.
//!
//! Evaluations are pure functions of the state: warm starts are read from the state and written
//! to stage buffers, committed only at the end of the step. So an evaluation requested between
//! steps (for a measurement, [`System::evaluated`](super::System::evaluated)) is reused by the
//! next step and changes nothing: a measured and an unmeasured run are bit-identical, and so is
//! a run saved and reloaded at any step.
//!
//! [`contact_law`]: super::contact_law
//! [`motion`]: super::motion

use super::contact_law::{self, PairPass, SpringInput, StageBuffers};
use super::error::CoreError;
use super::geometry::Ellipse;
use super::geometry::broad_phase::{CellList, PairList};
use super::geometry::narrow_phase::{
    PairWarmStart, grown_apart_on_centre_line, grown_apart_scaled,
};
use super::guards::{PassReport, StepFailure, StepFailureKind};
use super::model::Model;
use super::motion::{self, Advance, Mobility, ParticlePass, Scratch, body_of};
use super::parallel;
use super::params::{FluidDilation, Integrator};
use super::state::{Dof, WallState};
use super::units::PRESSURE;
use std::f64::consts::TAU;
use std::time::Instant;

/// Velocities of the walls at one stage.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct WallVelocity {
    pub(super) top_vy: f64,
    pub(super) bottom_vx: f64,
    pub(super) top_vx: f64,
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

/// The scratch memory of the step: per-particle bodies, forces and velocities of both stages,
/// the pair passes' stage buffers, the walls' stage velocities and the cell list. Nothing here is
/// part of the persistent state ([`SystemState`](super::SystemState)) except through a commit.
#[derive(Clone, Debug, Default)]
pub(super) struct StepBuffers {
    /// Each particle's body (centre, shape matrix), refreshed after every move.
    pub(super) bodies: Vec<Ellipse>,
    /// Per-particle start-of-step pose and summed force.
    pub(super) scratch: Vec<Scratch>,
    /// Velocities at stage 0 and 1.
    pub(super) vel: [Vec<Dof>; 2],
    /// The pair pass's outputs at stage 0 and 1.
    pub(super) stage: [StageBuffers; 2],
    /// The walls' velocities at stage 0 and 1.
    pub(super) wall_velocity: [WallVelocity; 2],
    /// The wall state at the start of the step.
    pub(super) walls0: WallState,
    /// Whether stage 0 has been evaluated at the current state (by [`System::evaluated`]).
    pub(super) stage0_current: bool,
    /// The report of the stage-0 evaluation made by [`System::evaluated`] (for a
    /// measurement), which the next step reuses instead of evaluating again: its overlaps and
    /// non-finite forces are the step's too.
    pub(super) stage0_report: PassReport,
    /// The report of the last step.
    pub(super) last_report: PassReport,
    /// The cell list of the broad phase.
    pub(super) cells: CellList,
}

impl StepBuffers {
    /// Buffers for `bodies.len()` particles.
    pub(super) fn new(bodies: Vec<Ellipse>) -> StepBuffers {
        let total = bodies.len();
        StepBuffers {
            bodies,
            scratch: vec![Scratch::default(); total],
            vel: [vec![Dof::default(); total], vec![Dof::default(); total]],
            ..StepBuffers::default()
        }
    }
}

// ----- stepping --------------------------------------------------------------------------

/// Advance one time step. If the step produced a non-finite value or tripped a guard (see
/// [`System::set_guards`]), it is undone — the system stays at the state the step started
/// from, which is finite — and the error names the step, the particle or pair, and the
/// quantity. The overlap guard sees the overlaps of every force evaluation of the step, the
/// first of which is the start state itself: a trip there means the start state (reached by
/// the previous step, whose own start is not kept) is the first one beyond the limit.
pub(super) fn step(
    m: &mut Model,
    buf: &mut StepBuffers,
    counters: &mut StepCounters,
) -> Result<(), CoreError> {
    if needs_rebuild(m, buf) {
        rebuild(m, buf, counters);
    }
    let dt = m.derived.dt;
    let t0 = m.time;
    let walls_before = m.walls;
    let last = m.params.integrator.stages() - 1;
    let mut report = match m.params.integrator {
        Integrator::Euler => {
            let mut r = if buf.stage0_current {
                PassReport::merge(
                    buf.stage0_report,
                    particle_pass(m, buf, counters, 0, Advance::Euler),
                )
            } else {
                evaluate_stage(m, buf, counters, 0, Advance::Euler)
            };
            r.max_displacement2 = r.max_displacement2.max(advance_walls(m, buf, Advance::Euler));
            r
        }
        Integrator::Heun => {
            let r0 = if buf.stage0_current {
                PassReport::merge(
                    buf.stage0_report,
                    particle_pass(m, buf, counters, 0, Advance::Predictor),
                )
            } else {
                evaluate_stage(m, buf, counters, 0, Advance::Predictor)
            };
            advance_walls(m, buf, Advance::Predictor);
            m.time = t0 + dt;
            let mut r = evaluate_stage(m, buf, counters, 1, Advance::Corrector);
            let wall_d2 = advance_walls(m, buf, Advance::Corrector);
            r.max_displacement2 = r.max_displacement2.max(wall_d2);
            r.nonfinite |= r0.nonfinite;
            r.max_overlap_ratio = r.max_overlap_ratio.max(r0.max_overlap_ratio);
            r
        }
    };
    if !m.walls.is_none_or(|w| w.top_y.is_finite()) {
        report.nonfinite = true;
    }
    if let Some(problem) = check_step(m, buf, &report, last) {
        rollback(m, buf, t0, walls_before);
        return Err(CoreError::Step(StepFailure { step: m.steps + 1, time: t0, kind: problem }));
    }
    commit_springs(m, buf, counters, m.params.integrator);
    // The last stage's warm starts become the state's (the old ones are overwritten at the
    // next evaluation).
    std::mem::swap(&mut m.warm, &mut buf.stage[last].warm);
    m.time = t0 + dt;
    let g0 = m.drive.shear_rate(t0).abs();
    let g1 = m.drive.shear_rate(t0 + dt).abs();
    m.accumulated_strain += match m.params.integrator {
        Integrator::Heun => 0.5 * dt * (g0 + g1),
        Integrator::Euler => dt * g0,
    };
    m.steps += 1;
    counters.steps += 1;
    buf.stage0_current = false;
    buf.last_report = report;
    Ok(())
}

fn needs_rebuild(m: &Model, buf: &StepBuffers) -> bool {
    let half_skin = 0.5 * m.params.skin;
    buf.last_report.max_displacement2 > half_skin * half_skin
}

/// Evaluate one stage: the contact law, then the particle pass.
pub(super) fn evaluate_stage(
    m: &mut Model,
    buf: &mut StepBuffers,
    counters: &mut StepCounters,
    s: usize,
    advance: Advance,
) -> PassReport {
    let start = Instant::now();
    let frictional = m.params.friction > 0.0;
    let (stage0, stage1) = buf.stage.split_at_mut(1);
    let (out, warm_in, springs) = if s == 0 {
        let springs = if frictional { SpringInput::State(&m.springs) } else { SpringInput::None };
        (&mut stage0[0], &m.warm[..], springs)
    } else {
        let springs = if frictional {
            SpringInput::Predicted { stage0: &stage0[0], velocity: &buf.vel[0], dt: m.derived.dt }
        } else {
            SpringInput::None
        };
        (&mut stage1[0], &stage0[0].warm[..], springs)
    };
    let pass = PairPass {
        bodies: &buf.bodies,
        pairs: &m.pairs,
        warm_in,
        springs,
        normal_stiffness: m.derived.normal_stiffness,
        tangential_stiffness: m.derived.tangential_stiffness,
        friction: m.params.friction,
    };
    let pair_report = pass.run(m.params.discs(), out);
    counters.pair_secs += start.elapsed().as_secs_f64();
    counters.pair_evaluations += m.pairs.len() as u64;
    counters.contact_evaluations += pair_report.contacts;
    let particle_report = particle_pass(m, buf, counters, s, advance);
    PassReport::merge(pair_report, particle_report)
}

/// The walls' forces and velocities (first: a fluid dilating with the cell moves with the top
/// wall), then gather forces, compute velocities and advance the mobile particles.
fn particle_pass(
    m: &mut Model,
    buf: &mut StepBuffers,
    counters: &mut StepCounters,
    s: usize,
    advance: Advance,
) -> PassReport {
    let start = Instant::now();
    let rate = m.drive.shear_rate(m.time);
    let y_mid = m.walls.map_or(0.0, |w| 0.5 * w.top_y);
    let n = m.n_mobile;
    // Wall particles first: their contact forces (the top wall's F_y drives it) and velocities,
    // which a fluid dilating with the cell needs before the particles' velocities.
    for p in n..m.n_total() {
        buf.scratch[p].force = motion::gather(&buf.stage[s].force, &m.pairs, p);
    }
    let mut fluid_dilation = 0.0;
    if let Some(w) = m.walls {
        let top = m.top_wall_range();
        let fy: f64 = top.clone().map(|p| buf.scratch[p].force.y).sum();
        let zeta = m.top_wall_drag * m.derived.drag.drag_minor() * m.params.wall_drag_scale;
        let h = w.top_y;
        let v = WallVelocity {
            top_vy: (fy - PRESSURE * m.lx) / zeta,
            bottom_vx: -0.5 * rate * h,
            top_vx: 0.5 * rate * h,
        };
        buf.wall_velocity[s] = v;
        for p in m.bottom_wall_range() {
            buf.vel[s][p] = Dof { x: v.bottom_vx, y: 0.0, theta: 0.0 };
        }
        for p in top {
            buf.vel[s][p] = Dof { x: v.top_vx, y: v.top_vy, theta: 0.0 };
        }
        if m.params.fluid_dilation == FluidDilation::Affine {
            fluid_dilation = v.top_vy / h;
        }
    }
    let (vel0, vel1) = buf.vel.split_at_mut(1);
    let (vel_out, vel0): (&mut [Dof], &[Dof]) =
        if s == 0 { (&mut vel0[0][..n], &[]) } else { (&mut vel1[0][..n], &vel0[0][..]) };
    let pass = ParticlePass {
        force: &buf.stage[s].force,
        pairs: &m.pairs,
        external: m.external_force.as_deref(),
        a: &m.a,
        rotational_mobility: &m.rotational_mobility,
        translational_scale: &m.translational_scale,
        ref_pos: &m.ref_pos,
        ref_theta: &m.ref_theta,
        shear_rate: rate,
        y_mid,
        fluid_dilation,
        mobility: Mobility::new(&m.derived),
        dt: m.derived.dt,
        advance,
        vel0,
        discs: m.params.discs(),
    };
    let report = parallel::map_reduce4(
        &mut m.pose[..n],
        &mut buf.scratch[..n],
        vel_out,
        &mut buf.bodies[..n],
        |base, pose, scratch, vel, bodies| pass.run(base, pose, scratch, vel, bodies),
        PassReport::merge,
    )
    .unwrap_or_default();
    counters.particle_secs += start.elapsed().as_secs_f64();
    report
}

/// Advance the wall state with the stage velocities and move the wall particles; returns
/// the largest squared displacement of a wall particle since the last rebuild.
fn advance_walls(m: &mut Model, buf: &mut StepBuffers, advance: Advance) -> f64 {
    let Some(mut w) = m.walls else { return 0.0 };
    let dt = m.derived.dt;
    let v0 = buf.wall_velocity[0];
    match advance {
        Advance::None => return 0.0,
        Advance::Predictor | Advance::Euler => {
            buf.walls0 = w;
            w.top_y += dt * v0.top_vy;
            w.bottom_offset += dt * v0.bottom_vx;
            w.top_offset += dt * v0.top_vx;
        }
        Advance::Corrector => {
            let v1 = buf.wall_velocity[1];
            let w0 = buf.walls0;
            w.top_y = w0.top_y + 0.5 * dt * (v0.top_vy + v1.top_vy);
            w.bottom_offset = w0.bottom_offset + 0.5 * dt * (v0.bottom_vx + v1.bottom_vx);
            w.top_offset = w0.top_offset + 0.5 * dt * (v0.top_vx + v1.top_vx);
        }
    }
    m.walls = Some(w);
    place_wall_particles(m, buf);
    let mut d2max = 0.0_f64;
    for p in m.n_mobile..m.n_total() {
        let (rx, ry) = m.ref_pos[p];
        let (dx, dy) = (m.pose[p].x - rx, m.pose[p].y - ry);
        d2max = d2max.max(dx * dx + dy * dy);
    }
    d2max
}

/// Set wall particle positions and bodies from the wall state.
pub(super) fn place_wall_particles(m: &mut Model, buf: &mut StepBuffers) {
    let Some(w) = m.walls else { return };
    let n = m.n_mobile;
    for k in 0..m.n_bottom + m.n_top {
        let p = n + k;
        let (offset, y) =
            if k < m.n_bottom { (w.bottom_offset, 0.0) } else { (w.top_offset, w.top_y) };
        m.pose[p].x = m.wall_base_x[k] + offset - m.wall_image[k];
        m.pose[p].y = y;
        buf.bodies[p] = body_of(&m.pose[p], m.a[p], m.b[p]);
    }
}

fn commit_springs(
    m: &mut Model,
    buf: &StepBuffers,
    counters: &mut StepCounters,
    integrator: Integrator,
) {
    if m.params.friction <= 0.0 {
        return;
    }
    let start = Instant::now();
    let stage1 = match integrator {
        Integrator::Heun => Some((&buf.stage[1], &buf.vel[1][..])),
        Integrator::Euler => None,
    };
    contact_law::commit_springs(
        &mut m.springs,
        &m.pairs,
        &buf.stage[0],
        &buf.vel[0],
        stage1,
        m.derived.dt,
    );
    counters.spring_secs += start.elapsed().as_secs_f64();
}

/// Wrap positions and angles, re-derive the directions, rebuild the pair list and carry the
/// contact history over to it.
pub(super) fn rebuild(m: &mut Model, buf: &mut StepBuffers, counters: &mut StepCounters) {
    let start = Instant::now();
    let lx = m.lx;
    for p in &mut m.pose[..m.n_mobile] {
        p.x -= lx * (p.x / lx).floor();
        if p.x >= lx {
            // x was a rounding error below 0.
            p.x = 0.0;
        }
        p.theta -= TAU * (p.theta / TAU).round();
        let (sin, cos) = p.theta.sin_cos();
        (p.cos, p.sin) = (cos, sin);
    }
    m.ref_theta.clear();
    m.ref_theta.extend(m.pose.iter().map(|p| p.theta));
    if let Some(w) = &mut m.walls {
        w.bottom_offset -= lx * (w.bottom_offset / lx).floor();
        w.top_offset -= lx * (w.top_offset / lx).floor();
        for k in 0..m.n_bottom + m.n_top {
            let offset = if k < m.n_bottom { w.bottom_offset } else { w.top_offset };
            m.wall_image[k] = if m.wall_base_x[k] + offset >= lx { lx } else { 0.0 };
        }
    }
    place_wall_particles(m, buf);
    for p in 0..m.n_mobile {
        buf.bodies[p] = body_of(&m.pose[p], m.a[p], m.b[p]);
    }
    let x: Vec<f64> = m.pose.iter().map(|p| p.x).collect();
    let y: Vec<f64> = m.pose.iter().map(|p| p.y).collect();
    let old = std::mem::take(&mut m.pairs);
    let mut new = PairList::default();
    buf.cells.build(&x, &y, &m.a, &m.group, lx, m.params.skin, &mut new);
    if !m.params.discs() {
        // Ellipses: drop the pairs whose bodies grown by half the skin are apart, on the centre
        // line (cheap; about 45 % of the bounding-circle pairs of a dense packing at α = 3 and
        // s = 0.1) or else by Perram–Wertheim on bodies scaled to contain the grown ones (a
        // further eighth of the list at s = 0.03, side-by-side pairs): they cannot touch before
        // some boundary point has moved half a skin, which triggers the next rebuild
        // (`motion::boundary_displacement2`).
        let margin = 0.5 * m.params.skin;
        let bodies = &buf.bodies;
        new.retain(m.n_total(), |i, j, shift| {
            let (bi, bj) = (&bodies[i], &bodies[j]);
            let (rx, ry) = (bj.x + shift - bi.x, bj.y - bi.y);
            !(grown_apart_on_centre_line(bi, bj, rx, ry, margin)
                || grown_apart_scaled(bi, bj, rx, ry, margin))
        });
    }
    // Carry warm starts and springs over by a merge join on (i, j).
    let frictional = m.params.friction > 0.0;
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
            warm[k] = m.warm[k_old];
            if frictional {
                springs[k] = m.springs[k_old];
            }
        }
    }
    m.pairs = new;
    m.warm = warm;
    m.springs = springs;
    m.ref_pos.clear();
    m.ref_pos.extend(m.pose.iter().map(|p| (p.x, p.y)));
    buf.last_report.max_displacement2 = 0.0;
    buf.stage0_current = false;
    counters.rebuilds += 1;
    counters.rebuild_secs += start.elapsed().as_secs_f64();
}

/// What is wrong with the step just computed, if anything (the stage buffers and scratch
/// still hold its values).
fn check_step(
    m: &Model,
    buf: &StepBuffers,
    report: &PassReport,
    last: usize,
) -> Option<StepFailureKind> {
    let n = m.n_mobile;
    if report.nonfinite {
        for p in 0..n {
            let q = &m.pose[p];
            if !(q.x.is_finite() && q.y.is_finite() && q.theta.is_finite()) {
                return Some(StepFailureKind::NonFinitePosition { particle: p });
            }
            let f = &motion::gather(&buf.stage[last].force, &m.pairs, p);
            if !(f.x.is_finite() && f.y.is_finite() && f.theta.is_finite()) {
                return Some(StepFailureKind::NonFiniteForce { particle: p });
            }
            for v in &buf.vel {
                if !(v[p].x.is_finite() && v[p].y.is_finite() && v[p].theta.is_finite()) {
                    return Some(StepFailureKind::NonFiniteVelocity { particle: p });
                }
            }
        }
        if m.walls.is_some_and(|w| !w.top_y.is_finite()) {
            return Some(StepFailureKind::NonFiniteWall);
        }
        return Some(StepFailureKind::NonFiniteUnlocated);
    }
    if let Some(limit) = m.guards.max_overlap_ratio
        && report.max_overlap_ratio > limit
    {
        // The pair, in whichever evaluation of the step it tripped.
        let mut worst = (0.0, 0, 0);
        for stage in &buf.stage[..=last] {
            for k in 0..m.pairs.len() {
                if stage.warm[k].in_contact() {
                    let (i, j) = (m.pairs.i[k] as usize, m.pairs.j[k] as usize);
                    let r = stage.contact[k].overlap / (m.b[i] + m.b[j]);
                    if r > worst.0 {
                        worst = (r, i, j);
                    }
                }
            }
        }
        let (r, i, j) = worst;
        let ratio = r.max(report.max_overlap_ratio);
        return Some(StepFailureKind::Overlap { i, j, ratio, limit });
    }
    if let (Some((lo, hi)), Some(w)) = (m.guards.gap_range, m.walls)
        && !(lo..=hi).contains(&w.top_y)
    {
        return Some(StepFailureKind::GapRunaway { gap: w.top_y, lo, hi });
    }
    None
}

/// Undo the step that started at time `t0`: poses from the start-of-step copies, walls, time.
fn rollback(m: &mut Model, buf: &mut StepBuffers, t0: f64, walls: Option<WallState>) {
    let n = m.n_mobile;
    for p in 0..n {
        m.pose[p] = buf.scratch[p].pose0;
        buf.bodies[p] = body_of(&m.pose[p], m.a[p], m.b[p]);
    }
    m.walls = walls;
    place_wall_particles(m, buf);
    m.time = t0;
    buf.stage0_current = false;
}
