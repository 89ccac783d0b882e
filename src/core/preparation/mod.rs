//! Preparations (docs/MODEL.md, "Preparations"): a random (non-directional) packing compressed
//! under the imposed pressure, and a pre-sheared packing (random, then steady shear at a viscous
//! number J, then shear stopped and settled).
//!
//! Compressing a dilute start at k_n/P = 3×10⁴ takes ~10⁷ steps, so the default schedule
//! compresses with soft contacts and ramps the stiffness geometrically to the target, settling at
//! each stage; the last stage is always at the target parameters and runs until the packing is
//! settled (relative change of φ per t0 below 10⁻⁸ and max |u| t0/d̄ below 10⁻⁶) or a stated cap.
//! The record of what ran (each stage's settings, steps and whether it settled) is returned with
//! the system and stored in state files.

use super::drive::Drive;
use super::error::CoreError;
use super::geometry::Ellipse;
use super::geometry::narrow_phase::perram_wertheim;
use super::params::ModelParams;
use super::rng::Rng;
use super::state::{Particle, WallRow, WallsSpec};
use super::system::System;
use super::units::mean_major_semi_axis;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Packing fraction of the random start (docs/MODEL.md: φ ≈ 0.3).
pub const INITIAL_PACKING_FRACTION: f64 = 0.3;
/// Target packing fraction used to size L_x so that the settled packing is roughly square.
pub const SQUARE_PACKING_FRACTION: f64 = 0.8;
/// Settling criterion: relative change of the wall gap (hence of φ) per t0.
pub const SETTLED_GAP_RATE: f64 = 1e-8;
/// Settling criterion: max |u| t0/d̄ over mobile particles.
pub const SETTLED_VELOCITY: f64 = 1e-6;
/// Random sequential placement gives up after this many attempts per particle.
const PLACEMENT_ATTEMPTS: usize = 100_000;

/// What particles to make.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PackingSpec {
    /// Number of mobile particles N.
    pub count: usize,
    /// Aspect ratio α.
    pub aspect_ratio: f64,
    /// Polydispersity p: a uniform in [(1−p)ā, (1+p)ā].
    pub polydispersity: f64,
    /// Seed of the random placement.
    pub seed: u64,
}

impl PackingSpec {
    /// Reject impossible specs.
    pub fn validate(&self) -> Result<(), CoreError> {
        if self.count < 1 {
            return Err(CoreError::Parameter {
                field: "count",
                value: self.count as f64,
                allowed: "N ≥ 1",
            });
        }
        if !(self.polydispersity >= 0.0 && self.polydispersity < 1.0) {
            return Err(CoreError::Parameter {
                field: "polydispersity",
                value: self.polydispersity,
                allowed: "0 ≤ p < 1",
            });
        }
        if !(self.aspect_ratio >= 1.0 && self.aspect_ratio <= super::params::MAX_ASPECT_RATIO) {
            return Err(CoreError::Parameter {
                field: "aspect_ratio",
                value: self.aspect_ratio,
                allowed: "1 ≤ α ≤ 10",
            });
        }
        Ok(())
    }
}

/// When a schedule stage ends.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "until", rename_all = "snake_case")]
pub enum StopRule {
    /// When settled — |ẏ_w| t0/h and max |u| t0/d̄ below `tolerance` times the criteria of
    /// docs/MODEL.md (10⁻⁸, 10⁻⁶), with t0 that of the *target* stiffness, so that every stage is
    /// held to the same physical rates — or after `max_time_t0` (in units of the stage's t0).
    Settled {
        /// Cap, in units of t0 at the stage's stiffness.
        max_time_t0: f64,
        /// Multiplier of the settling criteria (1 for the final stage; looser for soft stages).
        tolerance: f64,
    },
    /// After this accumulated strain in the stage.
    Strain {
        /// Accumulated strain.
        strain: f64,
    },
}

/// One stage of a preparation schedule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScheduleStage {
    /// What the stage does, in words.
    pub label: String,
    /// k_n/P during the stage.
    pub stiffness: f64,
    /// δt/t0 during the stage.
    pub dt_over_t0: f64,
    /// Multiplier of the top wall's drag.
    pub wall_drag_scale: f64,
    /// Drive during the stage.
    pub drive: Drive,
    /// End of the stage.
    pub stop: StopRule,
}

/// How one stage went.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageRecord {
    /// The stage.
    pub stage: ScheduleStage,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time.
    pub time: f64,
    /// Whether the settling criterion was met (for `Settled` stages).
    pub settled: bool,
    /// |ẏ_w| t0/h at the end (t0 of the target stiffness).
    pub gap_rate: f64,
    /// max |u| t0/d̄ at the end (t0 of the target stiffness).
    pub max_velocity: f64,
}

/// The record of a preparation: stored with the state so that it can be reproduced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PreparationRecord {
    /// "random" or "presheared".
    pub kind: String,
    /// The packing spec (with its seed).
    pub packing: PackingSpec,
    /// What ran.
    pub stages: Vec<StageRecord>,
}

/// Progress of a preparation, for progress bars.
#[derive(Clone, Debug, PartialEq)]
pub struct Progress<'a> {
    /// Index of the stage running.
    pub stage: usize,
    /// Number of stages.
    pub stages: usize,
    /// Label of the stage.
    pub label: &'a str,
    /// Fraction of the stage's cap done (0–1).
    pub fraction: f64,
    /// Steps in the stage so far.
    pub steps: u64,
    /// Latest settling measures (|ẏ_w| t0/h, max |u| t0/d̄), for `Settled` stages.
    pub settling: Option<(f64, f64)>,
}

/// Options of the default schedules.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScheduleOptions {
    /// k_n/P during the dilute compression (the target is used if it is softer).
    pub compression_stiffness: f64,
    /// δt/t0 during the dilute compression (the contact network is sparse, so a larger step
    /// than the target's is stable there).
    pub compression_dt_over_t0: f64,
    /// Factor between successive stiffness stages of the ramp.
    pub ramp_factor: f64,
    /// Cap of the dilute compression, in units of its t0.
    pub compression_max_time_t0: f64,
    /// Cap of each soft stage, in units of its t0.
    pub stage_max_time_t0: f64,
    /// Cap of the final settling at the target, in units of its t0.
    pub settle_max_time_t0: f64,
    /// Settling tolerance of the soft stages, as a multiple of the final criteria (in physical
    /// rates). Below 1: the soft stages must finish the slow, drag-limited rearrangements
    /// (compaction, recompaction after a pre-shear), leaving only the fast elastic relaxation to
    /// the final stage at the target stiffness.
    pub soft_tolerance: f64,
    /// k_n/P during the pre-shear (the target is used if it is softer).
    pub preshear_stiffness: f64,
}

impl Default for ScheduleOptions {
    fn default() -> Self {
        ScheduleOptions {
            compression_stiffness: 30.0,
            compression_dt_over_t0: 0.2,
            ramp_factor: 10.0,
            compression_max_time_t0: 1e5,
            stage_max_time_t0: 2e4,
            settle_max_time_t0: 3e4,
            soft_tolerance: 0.1,
            preshear_stiffness: 1e3,
        }
    }
}

/// Draw a major semi-axis from the size distribution.
fn draw_major(rng: &mut Rng, spec: &PackingSpec) -> f64 {
    let a_mean = mean_major_semi_axis(spec.aspect_ratio);
    rng.range((1.0 - spec.polydispersity) * a_mean, (1.0 + spec.polydispersity) * a_mean)
}

/// A rigid wall row tiling [0, lx) without gaps: particles drawn from the size distribution
/// with random angles, placed so that their chords along the wall line cover it (the spacing is
/// shrunk uniformly to fit, so neighbouring chords overlap slightly).
pub fn wall_row(rng: &mut Rng, spec: &PackingSpec, lx: f64) -> WallRow {
    let mut row = WallRow::default();
    let mut chords = Vec::new();
    let mut total = 0.0;
    while total < lx {
        let a = draw_major(rng, spec);
        let b = a / spec.aspect_ratio;
        let theta = rng.range(0.0, PI);
        let (s, c) = theta.sin_cos();
        // Half-chord of the ellipse along the horizontal line through its centre.
        let half = 1.0 / ((c / a).powi(2) + (s / b).powi(2)).sqrt();
        chords.push(half);
        row.a.push(a);
        row.b.push(b);
        row.theta.push(theta);
        total += 2.0 * half;
    }
    let scale = lx / total;
    let mut start = 0.0;
    for half in chords {
        row.x.push(((start + half) * scale).min(lx.next_down()));
        start += 2.0 * half;
    }
    row
}

/// A random non-overlapping start at packing fraction φ0 between two walls, with L_x sized for a
/// roughly square settled packing (and long enough for unique periodic images).
pub fn random_layout(
    spec: &PackingSpec,
    phi0: f64,
    skin: f64,
) -> Result<(f64, Vec<Particle>, WallsSpec), CoreError> {
    spec.validate()?;
    let mut rng = Rng::new(spec.seed);
    let n = spec.count;
    let mut sizes = Vec::with_capacity(n);
    for _ in 0..n {
        let a = draw_major(&mut rng, spec);
        sizes.push((a, a / spec.aspect_ratio));
    }
    let area: f64 = sizes.iter().map(|(a, b)| PI * a * b).sum();
    let a_max = (1.0 + spec.polydispersity) * mean_major_semi_axis(spec.aspect_ratio);
    let lx_min = 2.0 * (2.0 * a_max + skin) * (1.0 + 1e-9);
    let lx = (area / SQUARE_PACKING_FRACTION).sqrt().max(lx_min);
    let margin = 2.0 * a_max;
    let height = area / (phi0 * lx);
    let gap = height + 2.0 * margin;
    let bottom = wall_row(&mut rng, spec, lx);
    let top = wall_row(&mut rng, spec, lx);
    // Obstacles: wall particles (top ones at y = gap), then placed particles.
    let mut placed: Vec<Ellipse> = Vec::with_capacity(n + bottom.len() + top.len());
    for (row, y) in [(&bottom, 0.0), (&top, gap)] {
        for k in 0..row.len() {
            placed.push(Ellipse::new(row.x[k], y, row.a[k], row.b[k], row.theta[k]));
        }
    }
    // A coarse grid over centres for the overlap checks.
    let cell = 2.0 * a_max;
    let ncx = ((lx / cell).floor() as usize).max(1);
    let ncy = ((gap / cell).floor() as usize + 2).max(1);
    let mut grid: Vec<Vec<usize>> = vec![Vec::new(); ncx * ncy];
    let cell_of = |x: f64, y: f64| {
        let cx = ((x / lx * ncx as f64) as usize).min(ncx - 1);
        let cy = ((y / cell).max(0.0) as usize).min(ncy - 1);
        (cx, cy)
    };
    for (k, e) in placed.iter().enumerate() {
        let (cx, cy) = cell_of(e.x, e.y);
        grid[cy * ncx + cx].push(k);
    }
    let mut particles = Vec::with_capacity(n);
    for &(a, b) in &sizes {
        let mut ok = false;
        for _ in 0..PLACEMENT_ATTEMPTS {
            let x = rng.range(0.0, lx);
            let y = rng.range(margin, margin + height);
            let theta = rng.range(0.0, PI);
            let e = Ellipse::new(x, y, a, b, theta);
            let (cx, cy) = cell_of(x, y);
            let mut overlaps = false;
            'search: for dy in -1i64..=1 {
                let gy = cy as i64 + dy;
                if gy < 0 || gy >= ncy as i64 {
                    continue;
                }
                for dx in -1i64..=1 {
                    let gx = (cx as i64 + dx).rem_euclid(ncx as i64) as usize;
                    for &k in &grid[gy as usize * ncx + gx] {
                        let o = &placed[k];
                        let mut rx = o.x - x;
                        rx -= lx * (rx / lx).round();
                        let ry = o.y - y;
                        let reach = a + o.a;
                        if rx * rx + ry * ry >= reach * reach {
                            continue;
                        }
                        if perram_wertheim(&e, o, rx, ry, 0.5).overlap {
                            overlaps = true;
                            break 'search;
                        }
                    }
                }
            }
            if !overlaps {
                let k = placed.len();
                placed.push(e);
                grid[cy * ncx + cx].push(k);
                particles.push(Particle { x, y, theta, a, b });
                ok = true;
                break;
            }
        }
        if !ok {
            return Err(CoreError::Setup(format!(
                "could not place particle {} of {n} without overlaps at φ = {phi0}",
                particles.len() + 1
            )));
        }
    }
    // Index particles by height: the packing is sheared along x, so neighbours stay close in
    // index for the whole run, which keeps each thread's pairs and particles in its own cache.
    particles.sort_by(|p, q| p.y.total_cmp(&q.y).then(p.x.total_cmp(&q.x)));
    Ok((lx, particles, WallsSpec { bottom, top, gap }))
}

/// The default schedule to compress a dilute start to the target stiffness and settle it.
pub fn compression_schedule(target: &ModelParams, opts: &ScheduleOptions) -> Vec<ScheduleStage> {
    let mut stages = Vec::new();
    let mut k = opts.compression_stiffness.min(target.stiffness);
    stages.push(ScheduleStage {
        label: format!("compress at k_n/P = {k:.3e}"),
        stiffness: k,
        dt_over_t0: opts.compression_dt_over_t0,
        wall_drag_scale: 1.0,
        drive: Drive::None,
        stop: StopRule::Settled {
            max_time_t0: opts.compression_max_time_t0,
            tolerance: opts.soft_tolerance,
        },
    });
    stages.extend(ramp(k, target, opts));
    k = target.stiffness;
    stages.push(ScheduleStage {
        label: format!("settle at k_n/P = {k:.3e}"),
        stiffness: k,
        dt_over_t0: target.dt_over_t0,
        wall_drag_scale: 1.0,
        drive: Drive::None,
        stop: StopRule::Settled { max_time_t0: opts.settle_max_time_t0, tolerance: 1.0 },
    });
    stages
}

/// Geometric stiffness ramp from `from` (exclusive) to below the target.
fn ramp(from: f64, target: &ModelParams, opts: &ScheduleOptions) -> Vec<ScheduleStage> {
    let mut stages = Vec::new();
    let mut k = from * opts.ramp_factor;
    while k < target.stiffness {
        stages.push(ScheduleStage {
            label: format!("stiffen to k_n/P = {k:.3e}"),
            stiffness: k,
            dt_over_t0: target.dt_over_t0,
            wall_drag_scale: 1.0,
            drive: Drive::None,
            stop: StopRule::Settled {
                max_time_t0: opts.stage_max_time_t0,
                tolerance: opts.soft_tolerance,
            },
        });
        k *= opts.ramp_factor;
    }
    stages
}

/// The default pre-shear schedule that follows a random preparation: steady shear at
/// `viscous_number` for `strain`, then stop, ramp to the target stiffness and settle.
pub fn preshear_schedule(
    target: &ModelParams,
    viscous_number: f64,
    strain: f64,
    opts: &ScheduleOptions,
) -> Vec<ScheduleStage> {
    let k = opts.preshear_stiffness.min(target.stiffness);
    let mut stages = vec![ScheduleStage {
        label: format!("pre-shear at J = {viscous_number}, k_n/P = {k:.3e}"),
        stiffness: k,
        dt_over_t0: target.dt_over_t0,
        wall_drag_scale: 1.0,
        drive: Drive::Steady { viscous_number },
        stop: StopRule::Strain { strain },
    }];
    stages.push(ScheduleStage {
        label: format!("stop shear, settle at k_n/P = {k:.3e}"),
        stiffness: k,
        dt_over_t0: target.dt_over_t0,
        wall_drag_scale: 1.0,
        drive: Drive::None,
        stop: StopRule::Settled {
            max_time_t0: opts.stage_max_time_t0,
            tolerance: opts.soft_tolerance,
        },
    });
    stages.extend(ramp(k, target, opts));
    stages.push(ScheduleStage {
        label: format!("settle at k_n/P = {:.3e}", target.stiffness),
        stiffness: target.stiffness,
        dt_over_t0: target.dt_over_t0,
        wall_drag_scale: 1.0,
        drive: Drive::None,
        stop: StopRule::Settled { max_time_t0: opts.settle_max_time_t0, tolerance: 1.0 },
    });
    stages
}

/// How often (in steps) the settling criterion is checked.
const SETTLE_CHECK_EVERY: u64 = 50;

/// Settling measures (|ẏ_w| t0/h, max |u| t0/d̄) at the current state, with the given t0.
pub fn settling_measures(system: &mut System, t0: f64) -> (f64, f64) {
    let n = system.n_mobile();
    let gap = system.wall_gap().unwrap_or(1.0);
    let has_walls = system.walls().is_some();
    let ev = system.evaluated();
    let vy = if has_walls { ev.top_wall_velocity() } else { 0.0 };
    let vel = ev.velocities();
    let vmax = vel[..n].iter().map(|v| (v.x * v.x + v.y * v.y).sqrt()).fold(0.0, f64::max);
    (vy.abs() * t0 / gap, vmax * t0)
}

/// Run schedule stages on a system, ending each at its stop rule. `progress` is called now and
/// then; returning false from it cancels the preparation.
pub fn run_schedule(
    system: &mut System,
    target: &ModelParams,
    stages: &[ScheduleStage],
    progress: &mut dyn FnMut(&Progress) -> bool,
) -> Result<Vec<StageRecord>, CoreError> {
    let mut records = Vec::new();
    let target_t0 = super::params::Derived::new(target).contact_time;
    for (index, stage) in stages.iter().enumerate() {
        let mut params = target.clone();
        params.stiffness = stage.stiffness;
        params.dt_over_t0 = stage.dt_over_t0;
        params.wall_drag_scale = stage.wall_drag_scale;
        system.set_params(params)?;
        system.set_drive(stage.drive)?;
        let t0 = system.derived().contact_time;
        let start_time = system.time();
        let start_strain = system.accumulated_strain();
        let start_steps = system.steps();
        let mut settled = false;
        loop {
            let elapsed = system.time() - start_time;
            let fraction = match stage.stop {
                StopRule::Settled { max_time_t0, .. } => elapsed / (max_time_t0 * t0),
                StopRule::Strain { strain } => {
                    (system.accumulated_strain() - start_strain) / strain
                }
            };
            let steps = system.steps() - start_steps;
            if steps.is_multiple_of(SETTLE_CHECK_EVERY) {
                let mut settling = None;
                if let StopRule::Settled { tolerance, .. } = stage.stop {
                    let (gap_rate, vmax) = settling_measures(system, target_t0);
                    settling = Some((gap_rate, vmax));
                    if steps > 0
                        && gap_rate < tolerance * SETTLED_GAP_RATE
                        && vmax < tolerance * SETTLED_VELOCITY
                    {
                        settled = true;
                        break;
                    }
                }
                let p = Progress {
                    stage: index,
                    stages: stages.len(),
                    label: &stage.label,
                    fraction: fraction.min(1.0),
                    steps,
                    settling,
                };
                if !progress(&p) {
                    return Err(CoreError::Setup("preparation cancelled".into()));
                }
            }
            if fraction >= 1.0 {
                break;
            }
            system.step()?;
        }
        let (gap_rate, max_velocity) = settling_measures(system, target_t0);
        records.push(StageRecord {
            stage: stage.clone(),
            steps: system.steps() - start_steps,
            time: system.time() - start_time,
            settled,
            gap_rate,
            max_velocity,
        });
    }
    system.set_params(target.clone())?;
    Ok(records)
}

/// A random (non-directional) packing: random placement at φ ≈ 0.3, compressed under P and
/// settled at the target parameters. The system is returned at rest (drive none, clock reset).
pub fn prepare_random(
    target: &ModelParams,
    packing: &PackingSpec,
    opts: &ScheduleOptions,
    progress: &mut dyn FnMut(&Progress) -> bool,
) -> Result<(System, PreparationRecord), CoreError> {
    target.validate()?;
    packing.validate()?;
    if packing.aspect_ratio != target.aspect_ratio {
        return Err(CoreError::Setup("packing and model aspect ratios differ".into()));
    }
    let (lx, particles, walls) = random_layout(packing, INITIAL_PACKING_FRACTION, target.skin)?;
    let mut system = System::new(target.clone(), lx, &particles, Some(walls), Drive::None)?;
    let stages = compression_schedule(target, opts);
    let records = run_schedule(&mut system, target, &stages, progress)?;
    system.set_drive(Drive::None)?;
    system.reset_clock();
    Ok((
        system,
        PreparationRecord { kind: "random".into(), packing: packing.clone(), stages: records },
    ))
}

/// A pre-sheared packing: a random packing sheared steadily at `viscous_number` for `strain`,
/// then stopped and settled at the target parameters.
pub fn prepare_presheared(
    target: &ModelParams,
    packing: &PackingSpec,
    viscous_number: f64,
    strain: f64,
    opts: &ScheduleOptions,
    progress: &mut dyn FnMut(&Progress) -> bool,
) -> Result<(System, PreparationRecord), CoreError> {
    if !(strain > 0.0 && strain.is_finite()) {
        return Err(CoreError::Parameter {
            field: "presheared_strain",
            value: strain,
            allowed: "> 0",
        });
    }
    Drive::Steady { viscous_number }.validate()?;
    let (mut system, mut record) = prepare_random(target, packing, opts, progress)?;
    let stages = preshear_schedule(target, viscous_number, strain, opts);
    let more = run_schedule(&mut system, target, &stages, progress)?;
    record.stages.extend(more);
    record.kind = "presheared".into();
    system.set_drive(Drive::None)?;
    system.reset_clock();
    Ok((system, record))
}

/// A packing made of `copies` side-by-side copies of `system` along the periodic x direction
/// (positions x + k L_x, walls likewise), with a fresh contact history and the clock at zero.
/// Used to make large benchmark packings from a prepared small one.
pub fn replicate_x(system: &System, copies: usize) -> Result<System, CoreError> {
    if copies == 0 {
        return Err(CoreError::Setup("cannot replicate zero copies".into()));
    }
    let lx = system.lx();
    let pos = system.positions();
    let (a, b) = (system.major_semi_axes(), system.minor_semi_axes());
    let mut particles = Vec::with_capacity(system.n_mobile() * copies);
    let mut bottom = WallRow::default();
    let mut top = WallRow::default();
    for k in 0..copies {
        let shift = k as f64 * lx;
        for i in 0..system.n_mobile() {
            let p = pos[i];
            particles.push(Particle {
                x: p.x.rem_euclid(lx) + shift,
                y: p.y,
                theta: p.theta,
                a: a[i],
                b: b[i],
            });
        }
        for (range, row) in
            [(system.bottom_wall_range(), &mut bottom), (system.top_wall_range(), &mut top)]
        {
            for i in range {
                row.x.push(pos[i].x.rem_euclid(lx) + shift);
                row.a.push(a[i]);
                row.b.push(b[i]);
                row.theta.push(pos[i].theta);
            }
        }
    }
    let walls = system.wall_gap().map(|gap| WallsSpec { bottom, top, gap });
    particles.sort_by(|p, q| p.y.total_cmp(&q.y).then(p.x.total_cmp(&q.x)));
    System::new(system.params().clone(), lx * copies as f64, &particles, walls, Drive::None)
}
