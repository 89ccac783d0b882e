//! The sampling driver shared by `arrest run` and the viewer: it takes every sample due on the
//! schedule ([`SampleSchedule`]), hands each to the observers (tables, recordings, frames, the
//! viewer's history), collects the oscillation cycle in progress and, when one closes, its
//! averages and half-cycle stresses. Observers receive an [`Evaluated`] system: they read, they
//! cannot step or change it, so a run observed in any way is bit-identical to an unobserved one.

use crate::core::{Evaluated, System};
use crate::measure::asymmetry::{HalfCycleStress, forward_sign, half_cycle_stress};
use crate::measure::cycle::{CycleAverages, CycleSample, cycle_averages};
use crate::measure::instant::{self, MeasureSet, Sample, Window};
use crate::measure::schedule::{CycleBuffer, SampleSchedule};
use crate::scene::Preset;
use anyhow::Result;

/// Something that watches a run (tables, frames, movies, recordings, a viewer's plots): called
/// after every sample, after every oscillation cycle, and when the run ends.
pub trait Observer {
    /// Sample `index` was taken at the current state of `system`.
    fn sample(&mut self, system: Evaluated<'_>, index: u64, sample: &Sample) -> Result<()>;
    /// An oscillation period closed.
    fn cycle(&mut self, _cycle: &CycleRecord<'_>) -> Result<()> {
        Ok(())
    }
    /// The run ended (or stopped): flush and close.
    fn finish(&mut self) -> Result<()> {
        Ok(())
    }
}

/// One completed oscillation cycle.
#[derive(Clone, Copy, Debug)]
pub struct CycleRecord<'a> {
    /// Cycles completed before this one.
    pub index: u64,
    /// The sample that closed it (at ψ = 2π(index + 1) on the phase grid).
    pub at: &'a Sample,
    /// Its averages (J', μ', μ'', η', η'', shear-rate-averaged φ, Z, S2, θ).
    pub averages: CycleAverages,
    /// Its forward and backward half-cycle stresses.
    pub half: HalfCycleStress,
}

/// Where a sampler stands: what a checkpoint must keep to resume it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SamplerPosition {
    /// Index of the next sample on the schedule.
    pub next_sample: u64,
    /// Completed oscillation cycles.
    pub cycles_done: u64,
    /// Forward shear direction (sign of the initial θ_{e·ŷ}), for the half-cycle stresses.
    pub forward_sign: f64,
}

/// The schedule, the measurement window and set, and the cycle in progress.
#[derive(Clone, Debug)]
pub struct Sampler {
    schedule: SampleSchedule,
    wall_exclusion: f64,
    set: MeasureSet,
    position: SamplerPosition,
    cycle: Option<CycleBuffer>,
}

impl Sampler {
    /// The sampler of `preset`'s measurements on the schedule of `system`'s drive, starting at
    /// the first sample not behind the system's current state (0 at t = 0).
    pub fn new(preset: &Preset, system: &System) -> Sampler {
        let m = &preset.measure;
        let schedule =
            SampleSchedule::new(&system.drive().drive, m.samples_per_cycle as u64, m.sample_every);
        let position = SamplerPosition {
            next_sample: schedule.first_index(system),
            cycles_done: 0,
            forward_sign: 1.0,
        };
        Sampler {
            schedule,
            wall_exclusion: m.wall_exclusion,
            set: m.measure_set(),
            position,
            cycle: schedule.samples_per_cycle().map(CycleBuffer::new),
        }
    }

    /// A sampler continuing from a checkpoint: its position, and the samples of the cycle in
    /// progress (those after the last completed cycle).
    pub fn resumed(
        preset: &Preset,
        system: &System,
        position: SamplerPosition,
        cycle_samples: Vec<CycleSample>,
    ) -> Sampler {
        let mut s = Sampler::new(preset, system);
        s.position = position;
        s.cycle = s
            .schedule
            .samples_per_cycle()
            .map(|spc| CycleBuffer::resumed(spc, position.cycles_done * spc, cycle_samples));
        s
    }

    /// The schedule.
    pub fn schedule(&self) -> &SampleSchedule {
        &self.schedule
    }

    /// Where the sampler stands.
    pub fn position(&self) -> SamplerPosition {
        self.position
    }

    /// Whether the next sample is due at the system's current step.
    pub fn due(&self, system: &System) -> bool {
        self.schedule.due(system, self.position.next_sample)
    }

    /// Take every sample due at the current step (up to sample `last`, if given), calling the
    /// observers in order for each sample and each cycle it closes. Returns how many were taken.
    pub fn take_due(
        &mut self,
        system: &mut System,
        last: Option<u64>,
        observers: &mut [&mut dyn Observer],
    ) -> Result<u64> {
        let mut taken = 0;
        while last.is_none_or(|l| self.position.next_sample <= l) && self.due(system) {
            let k = self.position.next_sample;
            let ev = system.evaluated();
            let window = Window::new(&ev, self.wall_exclusion);
            let s = instant::sample(ev, &window, self.set);
            if k == 0 {
                self.position.forward_sign = forward_sign(s.mean_angle_deg);
            }
            for o in observers.iter_mut() {
                o.sample(ev, k, &s)?;
            }
            if let Some(buffer) = &mut self.cycle
                && let Some(samples) = buffer.push(k, CycleSample::of(&s))
            {
                let drive = ev.drive().drive;
                let amplitude = drive.parameters().0.unwrap_or(0.0);
                let averages = cycle_averages(samples, drive.shear_rate_amplitude(), amplitude);
                let half = half_cycle_stress(&samples[1..], self.position.forward_sign);
                let record =
                    CycleRecord { index: self.position.cycles_done, at: &s, averages, half };
                for o in observers.iter_mut() {
                    o.cycle(&record)?;
                }
                self.position.cycles_done += 1;
            }
            self.position.next_sample += 1;
            taken += 1;
        }
        Ok(taken)
    }

    /// The drive changed (γ0 or J' from a viewer's slider): the schedule depends only on the
    /// kind of drive, which a live change keeps, and phase and accumulated strain are
    /// continuous, so it continues; the cycle in progress mixes two drives and is dropped.
    pub fn drive_changed(&mut self) {
        if let Some(c) = &mut self.cycle {
            c.clear();
        }
    }
}
