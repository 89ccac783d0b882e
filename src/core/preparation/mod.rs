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

mod layout;

pub use layout::{
    INITIAL_PACKING_FRACTION, PackingSpec, SQUARE_PACKING_FRACTION, random_layout, replicate_x,
    wall_row,
};

use super::drive::Drive;
use super::error::CoreError;
use super::orientation::{
    OrientationDrift, STEADY_BLOCKS, STEADY_SAMPLES_PER_BLOCK, orientation_order,
};
use super::params::ModelParams;
use super::system::System;
use serde::{Deserialize, Serialize};

/// Settling criterion: relative change of the wall gap (hence of φ) per t0.
pub const SETTLED_GAP_RATE: f64 = 1e-8;
/// Settling criterion: max |u| t0/d̄ over mobile particles.
pub const SETTLED_VELOCITY: f64 = 1e-6;
/// When a schedule stage ends.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "until", rename_all = "snake_case")]
pub enum StopRule {
    /// When settled — |ẏ_w| t0/h and max |u| t0/d̄ below `tolerance` times the criteria of
    /// docs/MODEL.md (10⁻⁸, 10⁻⁶), with t0 that of the *target* stiffness, so that every stage is
    /// held to the same physical rates — or after `max_time_t0` (in units of the stage's t0).
    /// Both t0 are taken in the drag law's own time, f̄ t0 ([`System::mean_drag_factor`]; f̄ = 1
    /// as printed), so that a schedule does under a stronger drag what it does under the printed
    /// one, only slower (exactly so for a uniform factor, which only rescales time).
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
    /// When the orientation has stopped drifting — over the last `window` of strain, the means
    /// of S2 and of θ_{e·ŷ} (all mobile particles) in its first and second halves agree within
    /// twice their combined standard error (from [`STEADY_BLOCKS`] block means:
    /// [`OrientationDrift`]) — or after
    /// `max_strain`. The stage runs at least `window`.
    SteadyOrientation {
        /// Strain over which the halves are compared (and the least strain of the stage).
        window: f64,
        /// Cap, in accumulated strain.
        max_strain: f64,
    },
}

/// How a pre-shear ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PreshearStop {
    /// After a fixed accumulated strain (the first plan's rule: strain 5).
    Strain(f64),
    /// When S2 and θ stop drifting ([`StopRule::SteadyOrientation`]).
    Steady {
        /// Window of the no-drift test.
        window: f64,
        /// Cap.
        max_strain: f64,
    },
}

impl PreshearStop {
    /// Reject non-positive or non-finite strains.
    pub fn validate(&self) -> Result<(), CoreError> {
        let bad = |field, value| CoreError::Parameter { field, value, allowed: "> 0" };
        match *self {
            PreshearStop::Strain(g) if !(g > 0.0 && g.is_finite()) => {
                Err(bad("presheared_strain", g))
            }
            PreshearStop::Steady { window, .. } if !(window > 0.0 && window.is_finite()) => {
                Err(bad("presheared_window", window))
            }
            PreshearStop::Steady { window, max_strain }
                if max_strain.is_nan() || max_strain < window =>
            {
                Err(CoreError::Parameter {
                    field: "presheared_max_strain",
                    value: max_strain,
                    allowed: "≥ presheared_window",
                })
            }
            _ => Ok(()),
        }
    }

    fn rule(&self) -> StopRule {
        match *self {
            PreshearStop::Strain(strain) => StopRule::Strain { strain },
            PreshearStop::Steady { window, max_strain } => {
                StopRule::SteadyOrientation { window, max_strain }
            }
        }
    }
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
    /// Whether the settling criterion (for `Settled` stages) or the no-drift test (for
    /// `SteadyOrientation` stages) was met.
    pub settled: bool,
    /// Accumulated strain of the stage (0 for stages without shear).
    #[serde(default)]
    pub strain: f64,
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
    /// k_n/P during the pre-shear (the target is used if it is softer; the default, infinity,
    /// pre-shears at the target: a softer pre-shear leaves the arrested frictionless packing
    /// denser at the target, docs/MODEL-NOTES.md, "The pre-shear").
    pub preshear_stiffness: f64,
    /// k_n/P of the settling after the pre-shear (the pre-shear's is used if it is softer).
    /// Below the pre-shear's, the settling takes the compression's δt and cap, then ramps to
    /// the target: the recompaction is drag-limited, so soft contacts (a longer t0) take fewer
    /// steps. The default is [`DEFAULT_RESETTLE_STIFFNESS`]; `f64::INFINITY` settles at the
    /// pre-shear's stiffness.
    pub resettle_stiffness: f64,
}

/// The default k_n/P of the settling after the pre-shear, [`ScheduleOptions::resettle_stiffness`]
/// (docs/MODEL-NOTES.md, "The settling after the pre-shear"). At the paper's 3×10⁴ and N = 100
/// settling at 10³ and ramping back left the packing that settling at the target leaves, for
/// both frictions (h within 0.25 %, S2 within 0.007, θ within 2°), in 8 (frictional) and 37
/// (frictionless) times fewer steps; at N = 1000 settling at the target would take ≈ 10⁹ steps.
/// Softer is not safe: at 30 the demo scene recompacted with 3 % overlaps and kept them (φ +0.03,
/// θ 12° off). Targets at or below it settle at the target, as before.
pub const DEFAULT_RESETTLE_STIFFNESS: f64 = 1e3;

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
            preshear_stiffness: f64::INFINITY,
            resettle_stiffness: DEFAULT_RESETTLE_STIFFNESS,
        }
    }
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
/// `viscous_number` until `stop`, then stop the shear, ramp to the target stiffness and settle.
pub fn preshear_schedule(
    target: &ModelParams,
    viscous_number: f64,
    stop: PreshearStop,
    opts: &ScheduleOptions,
) -> Vec<ScheduleStage> {
    let k = opts.preshear_stiffness.min(target.stiffness);
    let mut stages = vec![ScheduleStage {
        label: format!("pre-shear at J = {viscous_number}, k_n/P = {k:.3e}"),
        stiffness: k,
        dt_over_t0: target.dt_over_t0,
        wall_drag_scale: 1.0,
        drive: Drive::Steady { viscous_number },
        stop: stop.rule(),
    }];
    let resettle = opts.resettle_stiffness.min(k);
    let (dt_over_t0, max_time_t0) = if resettle < k {
        (opts.compression_dt_over_t0, opts.compression_max_time_t0)
    } else {
        (target.dt_over_t0, opts.stage_max_time_t0)
    };
    stages.push(ScheduleStage {
        label: format!("stop shear, settle at k_n/P = {resettle:.3e}"),
        stiffness: resettle,
        dt_over_t0,
        wall_drag_scale: 1.0,
        drive: Drive::None,
        stop: StopRule::Settled { max_time_t0, tolerance: opts.soft_tolerance },
    });
    stages.extend(ramp(resettle, target, opts));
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
    // The drag law's own time unit (docs/MODEL-NOTES.md, "The curve over J = 0.0027–1"): under
    // a drag f̄ times the printed one a packing relaxes f̄ times slower, and the same force
    // imbalance moves it f̄ times slower, so caps and velocity tests are in f̄ t0.
    let drag_time = system.mean_drag_factor();
    let target_t0 = super::params::Derived::new(target).contact_time * drag_time;
    for (index, stage) in stages.iter().enumerate() {
        let mut params = target.clone();
        params.stiffness = stage.stiffness;
        params.dt_over_t0 = stage.dt_over_t0;
        params.wall_drag_scale = stage.wall_drag_scale;
        system.set_params(params)?;
        system.set_drive(stage.drive)?;
        let t0 = system.derived().contact_time * drag_time;
        let start_time = system.time();
        let start_strain = system.accumulated_strain();
        let start_steps = system.steps();
        let mut settled = false;
        let mut orientation = OrientationDrift::default();
        let mut next_sample = 0.0;
        loop {
            let elapsed = system.time() - start_time;
            let strain_done = system.accumulated_strain() - start_strain;
            let fraction = match stage.stop {
                StopRule::Settled { max_time_t0, .. } => elapsed / (max_time_t0 * t0),
                StopRule::Strain { strain } => strain_done / strain,
                StopRule::SteadyOrientation { max_strain, .. } => strain_done / max_strain,
            };
            if let StopRule::SteadyOrientation { window, .. } = stage.stop
                && strain_done >= next_sample
            {
                let n = system.n_mobile();
                let (s2, theta) = orientation_order((0..n).map(|i| system.direction(i)));
                orientation.add(s2, theta);
                next_sample += window / (STEADY_BLOCKS * STEADY_SAMPLES_PER_BLOCK) as f64;
                if orientation.steady() {
                    settled = true;
                    break;
                }
            }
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
            strain: system.accumulated_strain() - start_strain,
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

/// A pre-sheared packing: a random packing sheared steadily at `viscous_number` until `stop`
/// (docs/MODEL.md: "until steady state"), then stopped and settled at the target parameters.
pub fn prepare_presheared(
    target: &ModelParams,
    packing: &PackingSpec,
    viscous_number: f64,
    stop: PreshearStop,
    opts: &ScheduleOptions,
    progress: &mut dyn FnMut(&Progress) -> bool,
) -> Result<(System, PreparationRecord), CoreError> {
    stop.validate()?;
    Drive::Steady { viscous_number }.validate()?;
    let (mut system, mut record) = prepare_random(target, packing, opts, progress)?;
    let stages = preshear_schedule(target, viscous_number, stop, opts);
    let more = run_schedule(&mut system, target, &stages, progress)?;
    record.stages.extend(more);
    record.kind = "presheared".into();
    system.set_drive(Drive::None)?;
    system.reset_clock();
    Ok((system, record))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_soft_resettling_takes_the_compression_step_and_ramps_back_to_the_target() {
        let target = ModelParams { stiffness: 1e3, ..ModelParams::default() };
        let stop = PreshearStop::Strain(1.0);
        let at_target = preshear_schedule(&target, 0.1, stop, &ScheduleOptions::default());
        let stiffness: Vec<f64> = at_target.iter().map(|s| s.stiffness).collect();
        assert_eq!(stiffness, [1e3, 1e3, 1e3], "pre-shear, settle, settle: all at the target");
        let opts = ScheduleOptions { resettle_stiffness: 30.0, ..ScheduleOptions::default() };
        let soft = preshear_schedule(&target, 0.1, stop, &opts);
        let stiffness: Vec<f64> = soft.iter().map(|s| s.stiffness).collect();
        assert_eq!(stiffness, [1e3, 30.0, 300.0, 1e3], "soft settle, ramp, settle at the target");
        assert_eq!(soft[1].dt_over_t0, opts.compression_dt_over_t0);
        assert!(matches!(
            soft[1].stop,
            StopRule::Settled { max_time_t0, .. } if max_time_t0 == opts.compression_max_time_t0
        ));
        // A resettling stiffer than the pre-shear's is the pre-shear's.
        let stiff = ScheduleOptions { resettle_stiffness: 1e5, ..ScheduleOptions::default() };
        assert_eq!(preshear_schedule(&target, 0.1, stop, &stiff), at_target);
        // At the paper's stiffness the default settles at 10³ and ramps back; infinity keeps
        // the settling at the target.
        let paper = ModelParams { stiffness: 3e4, ..ModelParams::default() };
        let by_default = preshear_schedule(&paper, 0.1, stop, &ScheduleOptions::default());
        let stiffness: Vec<f64> = by_default.iter().map(|s| s.stiffness).collect();
        assert_eq!(stiffness, [3e4, 1e3, 1e4, 3e4], "settle at 10³, stiffen, settle at 3×10⁴");
        let at_paper = ScheduleOptions { resettle_stiffness: f64::INFINITY, ..opts };
        let stiffness: Vec<f64> =
            preshear_schedule(&paper, 0.1, stop, &at_paper).iter().map(|s| s.stiffness).collect();
        assert_eq!(stiffness, [3e4, 3e4, 3e4]);
    }
}
