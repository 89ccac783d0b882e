//! When the measurements are taken (docs/MODEL.md, "Measurements"), shared by `arrest run` and the
//! viewer so that both sample the same states:
//!
//! - oscillatory shear: `samples_per_cycle` samples per period, evenly spaced in the drive's
//!   phase ψ, sample k at ψ_k = 2π k / n_c; every n_c-th sample is at ψ = 2πm and closes one
//!   cycle and opens the next. Spacing in phase (not time) keeps the cycles on ψ = 2πm after a
//!   live change of γ0 or J', which changes the period but keeps the phase continuous;
//! - steady shear: every `sample_every` of accumulated strain γ_acc;
//! - no drive: every `sample_every` of time.
//!
//! Sample k is taken at the step nearest its schedule point: the first step whose clock,
//! advanced by half a step, has reached it. Indices count from the schedule's origin (ψ = 0,
//! γ_acc = 0, t = 0); [`SampleSchedule::first_index`] gives the first one still ahead of a state,
//! for a schedule restarted mid-run.
//!
//! [`CycleBuffer`] collects the samples of the cycle in progress and hands back each completed
//! period for [`super::cycle::cycle_averages`].

use super::cycle::CycleSample;
use crate::core::System;
use crate::core::drive::Drive;
use std::f64::consts::TAU;

/// What the schedule is evenly spaced in.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Spacing {
    /// Oscillation phase ψ: this many samples per period 2π.
    Phase {
        /// n_c.
        samples_per_cycle: u64,
    },
    /// Accumulated strain γ_acc, this far apart.
    AccumulatedStrain(f64),
    /// Time, this far apart (in η_f/P, the unit of `System::time`).
    Time(f64),
}

/// The sampling schedule of a drive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleSchedule {
    spacing: Spacing,
}

impl SampleSchedule {
    /// The schedule for `drive`: `samples_per_cycle` per period if it oscillates, otherwise one
    /// sample every `sample_every` (accumulated strain under steady shear, time without a
    /// drive). Both must be positive (the presets validate them).
    pub fn new(drive: &Drive, samples_per_cycle: u64, sample_every: f64) -> SampleSchedule {
        let spacing = match drive {
            Drive::Oscillatory { .. } => {
                Spacing::Phase { samples_per_cycle: samples_per_cycle.max(1) }
            }
            Drive::Steady { .. } => Spacing::AccumulatedStrain(sample_every),
            Drive::None => Spacing::Time(sample_every),
        };
        SampleSchedule { spacing }
    }

    /// n_c for an oscillatory drive.
    pub fn samples_per_cycle(&self) -> Option<u64> {
        match self.spacing {
            Spacing::Phase { samples_per_cycle } => Some(samples_per_cycle),
            _ => None,
        }
    }

    /// Where `system` is on the schedule, in sample spacings, `ahead` time from now
    /// (extrapolated at the current rate).
    fn position_at(&self, system: &System, ahead: f64) -> f64 {
        match self.spacing {
            Spacing::Phase { samples_per_cycle } => {
                system.drive().phase(system.time() + ahead) / TAU * samples_per_cycle as f64
            }
            Spacing::AccumulatedStrain(every) => {
                (system.accumulated_strain() + ahead * system.shear_rate().abs()) / every
            }
            Spacing::Time(every) => (system.time() + ahead) / every,
        }
    }

    /// Where `system` is on the schedule now, in sample spacings (sample k is at k).
    pub fn position(&self, system: &System) -> f64 {
        self.position_at(system, 0.0)
    }

    /// Whether sample `k` is due: the current step is the one nearest to its schedule point.
    pub fn due(&self, system: &System, k: u64) -> bool {
        self.position_at(system, 0.5 * system.derived().dt) >= k as f64
    }

    /// The first sample whose schedule point is not behind the current step (the ones before it
    /// were due at earlier steps): where a schedule started mid-run begins. At t = 0 it is 0.
    pub fn first_index(&self, system: &System) -> u64 {
        let behind = self.position_at(system, -0.5 * system.derived().dt);
        // The smallest k with k > behind.
        (behind.floor() + 1.0).max(0.0) as u64
    }
}

/// The samples of the oscillation cycle in progress: a cycle opens at a sample on ψ = 2πm and
/// closes n_c samples later at the next one, which also opens the following cycle.
#[derive(Clone, Debug, PartialEq)]
pub struct CycleBuffer {
    samples_per_cycle: usize,
    /// Schedule index of the first sample held.
    start: u64,
    samples: Vec<CycleSample>,
}

impl CycleBuffer {
    /// An empty buffer for cycles of `samples_per_cycle` samples.
    pub fn new(samples_per_cycle: u64) -> CycleBuffer {
        let n = samples_per_cycle.max(1) as usize;
        CycleBuffer { samples_per_cycle: n, start: 0, samples: Vec::with_capacity(n + 1) }
    }

    /// A buffer holding the cycle in progress (a resumed run's last rows), whose first sample is
    /// sample `start` of the schedule, on a cycle boundary.
    pub fn resumed(samples_per_cycle: u64, start: u64, samples: Vec<CycleSample>) -> CycleBuffer {
        CycleBuffer { start, samples, ..CycleBuffer::new(samples_per_cycle) }
    }

    /// The samples of the cycle in progress (all n_c + 1 of them right after it closed).
    pub fn samples(&self) -> &[CycleSample] {
        &self.samples
    }

    /// Add sample `k` of the schedule (on a cycle boundary when `k` is a multiple of n_c). Returns
    /// the completed period, n_c + 1 consecutive samples from boundary to boundary, when `s`
    /// closes one. A sample that does not follow the last one held (the schedule restarted)
    /// drops the cycle in progress; samples before the next boundary belong to no complete
    /// cycle and are not kept.
    pub fn push(&mut self, k: u64, s: CycleSample) -> Option<&[CycleSample]> {
        let n = self.samples_per_cycle;
        if self.samples.len() == n + 1 {
            // The last cycle closed: its last sample opens this one.
            self.samples.drain(..n);
            self.start += n as u64;
        }
        if !self.samples.is_empty() && k != self.start + self.samples.len() as u64 {
            self.samples.clear();
        }
        if self.samples.is_empty() {
            if !k.is_multiple_of(n as u64) {
                return None;
            }
            self.start = k;
        }
        self.samples.push(s);
        (self.samples.len() == n + 1).then_some(&self.samples[..])
    }

    /// Forget the cycle in progress (the drive changed).
    pub fn clear(&mut self) {
        self.samples.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::LiveChange;
    use crate::core::{ModelParams, Particle};
    use std::f64::consts::PI;

    /// One free ellipse in a periodic box under `drive` (the schedule reads only the clocks).
    fn free(drive: Drive) -> System {
        let p = ModelParams { stiffness: 100.0, friction: 0.0, ..ModelParams::default() };
        let e = Particle { x: 5.0, y: 0.0, theta: 0.0, a: 0.5, b: 0.5 / 3.0 };
        System::new(p, 10.0, &[e], None, drive).expect("a valid system")
    }

    /// Step until `until` is true, taking the due samples: (index, phase at the sample).
    fn run(
        system: &mut System,
        schedule: &SampleSchedule,
        next: &mut u64,
        mut until: impl FnMut(&System) -> bool,
        taken: &mut Vec<(u64, f64, f64)>,
    ) {
        loop {
            while schedule.due(system, *next) {
                taken.push((*next, system.drive().phase(system.time()), system.time()));
                *next += 1;
            }
            if until(system) {
                return;
            }
            system.step().expect("a free particle steps");
        }
    }

    #[test]
    fn oscillatory_samples_sit_on_the_phase_grid_and_cycles_close_at_zero_phase_after_a_change() {
        let n_c = 20u64;
        let drive = Drive::Oscillatory { strain_amplitude: 0.1, viscous_number: 0.1 };
        let mut system = free(drive);
        let schedule = SampleSchedule::new(&drive, n_c, 0.05);
        assert_eq!(schedule.samples_per_cycle(), Some(n_c));
        let mut next = schedule.first_index(&system);
        assert_eq!(next, 0, "a fresh schedule starts with sample 0 at t = 0");
        let mut taken = Vec::new();
        let period = drive.period().unwrap();
        // Half a step in phase: the largest distance of a sample from its grid point.
        let half_step = |s: &System| PI * s.derived().dt / s.drive().drive.period().unwrap();
        run(&mut system, &schedule, &mut next, |s| s.time() > 1.52 * period, &mut taken);
        let tol = half_step(&system) * (1.0 + 1e-9);
        for (i, &(k, phase, _)) in taken.iter().enumerate() {
            assert_eq!(k, i as u64, "consecutive indices");
            let grid = TAU * k as f64 / n_c as f64;
            assert!((phase - grid).abs() <= tol, "sample {k} at ψ = {phase}, grid {grid}");
        }
        // Mid-cycle, γ0 triples: the period changes, the phase stays continuous.
        let change = LiveChange { strain_amplitude: Some(0.3), ..Default::default() };
        system.set_live(change).unwrap();
        let restarted = SampleSchedule::new(&system.drive().drive, n_c, 0.05);
        assert_eq!(restarted.first_index(&system), next, "the grid continues");
        let changed_at = system.time();
        let mut buffer = CycleBuffer::new(n_c);
        let mut closed = Vec::new();
        let new_period = system.drive().drive.period().unwrap();
        let mut after = Vec::new();
        run(
            &mut system,
            &restarted,
            &mut next,
            |s| s.time() > changed_at + 2.5 * new_period,
            &mut after,
        );
        let tol = half_step(&system) * (1.0 + 1e-9);
        for &(k, phase, time) in &after {
            let grid = TAU * k as f64 / n_c as f64;
            assert!((phase - grid).abs() <= tol, "sample {k} at ψ = {phase}, grid {grid}");
            let s = CycleSample { time, strain: 0.3 * phase.sin(), ..sample(time) };
            if let Some(c) = buffer.push(k, s) {
                closed.push((c.first().unwrap().time, c.last().unwrap().time, c.len()));
            }
        }
        assert!(closed.len() >= 2, "two full cycles after the change: {closed:?}");
        for (t0, t1, len) in closed {
            assert!(t0 > changed_at, "no cycle mixes the two drives");
            assert_eq!(len as u64, n_c + 1);
            assert!(((t1 - t0) - new_period).abs() <= 1.01 * system.derived().dt, "one new period");
        }
    }

    #[test]
    fn steady_samples_sit_on_the_accumulated_strain_grid() {
        let drive = Drive::Steady { viscous_number: 0.1 };
        let mut system = free(drive);
        let every = 0.01;
        let schedule = SampleSchedule::new(&drive, 60, every);
        assert_eq!(schedule.samples_per_cycle(), None);
        let mut next = schedule.first_index(&system);
        assert_eq!(next, 0);
        let mut taken = Vec::new();
        run(&mut system, &schedule, &mut next, |s| s.accumulated_strain() > 0.1, &mut taken);
        assert_eq!(taken.len(), 11);
        let half = 0.5 * system.derived().dt * drive.shear_rate_amplitude() * (1.0 + 1e-9);
        for &(k, _, time) in &taken {
            let strain = drive.shear_rate_amplitude() * time;
            assert!((strain - k as f64 * every).abs() <= half, "sample {k} at γ = {strain}");
        }
    }

    fn sample(t: f64) -> CycleSample {
        CycleSample {
            time: t,
            strain: 0.0,
            shear_rate: 0.0,
            shear_stress: 0.0,
            packing_fraction: 0.0,
            contact_number: 0.0,
            nematic_order: 0.0,
            mean_angle_deg: 0.0,
        }
    }

    #[test]
    fn cycles_run_from_boundary_to_boundary_and_share_it() {
        let mut b = CycleBuffer::new(4);
        // Samples 2 and 3 come before the first boundary: no cycle holds them.
        for k in 2..4 {
            assert!(b.push(k, sample(k as f64)).is_none());
            assert!(b.samples().is_empty());
        }
        for k in 4..8 {
            assert!(b.push(k, sample(k as f64)).is_none());
        }
        let closed: Vec<f64> = b.push(8, sample(8.0)).unwrap().iter().map(|s| s.time).collect();
        assert_eq!(closed, vec![4.0, 5.0, 6.0, 7.0, 8.0]);
        for k in 9..12 {
            assert!(b.push(k, sample(k as f64)).is_none());
        }
        let closed: Vec<f64> = b.push(12, sample(12.0)).unwrap().iter().map(|s| s.time).collect();
        assert_eq!(closed, vec![8.0, 9.0, 10.0, 11.0, 12.0]);
    }

    #[test]
    fn a_gap_in_the_indices_drops_the_partial_cycle() {
        let mut b = CycleBuffer::new(4);
        for k in 0..3 {
            assert!(b.push(k, sample(k as f64)).is_none());
        }
        // Samples 3–6 never came (no clear): 7 follows no sample held, 8 opens a cycle.
        assert!(b.push(7, sample(7.0)).is_none());
        assert!(b.samples().is_empty());
        for k in 8..12 {
            assert!(b.push(k, sample(k as f64)).is_none());
        }
        let closed: Vec<f64> = b.push(12, sample(12.0)).unwrap().iter().map(|s| s.time).collect();
        assert_eq!(closed, vec![8.0, 9.0, 10.0, 11.0, 12.0]);
    }

    #[test]
    fn a_restart_drops_the_partial_cycle() {
        let mut b = CycleBuffer::new(4);
        for k in 0..3 {
            b.push(k, sample(k as f64));
        }
        // The schedule restarted (a live change): next boundary at index 8.
        b.clear();
        for k in 6..8 {
            assert!(b.push(k, sample(k as f64)).is_none());
        }
        for k in 8..12 {
            assert!(b.push(k, sample(k as f64)).is_none());
        }
        let closed = b.push(12, sample(12.0)).unwrap();
        assert_eq!(closed.first().unwrap().time, 8.0);
        assert_eq!(closed.len(), 5);
    }
}
