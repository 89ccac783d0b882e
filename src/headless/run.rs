//! The headless run: prepare a scene, drive it, sample the measurements, and write the data
//! files as they are produced (`timeseries.csv`, `cycles.csv`, `halfcycles.csv`), a checkpoint
//! every `run.checkpoint_secs`, and at the end `state.bin` and `summary.json`.
//!
//! Samples are taken on a fixed schedule that depends only on the simulated state: for
//! oscillatory drives at t_k = k T / samples_per_cycle (the step nearest to it), for steady shear
//! every `measure.sample_every` of accumulated strain, without a drive every `sample_every` of
//! time. The run ends right after its last sample (a whole number of periods for oscillatory
//! drives). Checkpoints record the state and the files' lengths, so a resumed run truncates the
//! files to the checkpoint and ends byte-identical to an uninterrupted one.

use super::progress::Progress;
use super::summary::{self, finite};
use crate::core::preparation::{PreparationRecord, Progress as PrepProgress};
use crate::core::stability::stability;
use crate::core::{Evaluated, Guards, System};
use crate::driver::rows::{CycleRow, HalfCycleRow, Row, TimeseriesRow};
use crate::driver::{CycleRecord, Observer, Sampler, SamplerPosition};
use crate::io::prepared::prepare;
use crate::io::state_file::{self, StateFile};
use crate::io::table::CsvTable;
use crate::measure::instant::Sample;
use crate::measure::schedule::SampleSchedule;
use crate::scene::preset::{DriveKind, OVERLAP_GUARD_CAP, OVERLAP_GUARD_FORCE, Preset};
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// An observer of a headless run (frames, movies, recordings): a [`driver::Observer`] that a
/// run may hand to its worker thread.
///
/// [`driver::Observer`]: crate::driver::Observer
pub trait RunObserver: Observer + Send {}
impl<T: Observer + Send> RunObserver for T {}

/// What to run and where.
pub struct RunRequest {
    /// The resolved preset.
    pub preset: Preset,
    /// Output directory.
    pub out: PathBuf,
    /// Thread count (None: all cores).
    pub threads: Option<usize>,
    /// No progress bar.
    pub quiet: bool,
    /// Cache of prepared states (None: no cache).
    pub cache: Option<PathBuf>,
}

/// Where the run stands, saved in checkpoints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct RunProgress {
    /// Index of the next sample.
    next_sample: u64,
    /// Completed oscillation cycles.
    cycles_done: u64,
    /// Forward shear direction (sign of the initial θ_{e·ŷ}).
    forward_sign: f64,
    /// Lengths of timeseries.csv, cycles.csv, halfcycles.csv at the checkpoint.
    csv_bytes: [u64; 3],
    /// Steps taken since the run started (for throughput).
    run_steps: u64,
    /// Wall gap at the start of the run (the runaway guard's reference).
    #[serde(default)]
    initial_gap: Option<f64>,
    /// Largest δn/(b_i + b_j) seen at any step of the run (how close it came to the guard).
    #[serde(default)]
    max_overlap_seen: f64,
}

/// The sampling plan of a preset: its schedule (shared with the viewer) and where it ends.
#[derive(Clone, Copy, Debug)]
struct Plan {
    schedule: SampleSchedule,
    /// Index of the last sample.
    last_sample: u64,
}

impl Plan {
    fn new(preset: &Preset) -> Plan {
        let drive = preset.drive();
        let m = &preset.measure;
        let schedule = SampleSchedule::new(&drive, m.samples_per_cycle as u64, m.sample_every);
        let last_sample = match preset.drive.kind {
            DriveKind::Oscillatory => {
                let per_cycle = 4.0 * preset.drive.strain_amplitude;
                let cycles = ((preset.run.strain / per_cycle).round() as u64).max(1);
                cycles * m.samples_per_cycle as u64
            }
            DriveKind::Steady => ((preset.run.strain / m.sample_every).round() as u64).max(1),
            DriveKind::None => ((preset.run.time / m.sample_every).round() as u64).max(1),
        };
        Plan { schedule, last_sample }
    }

    /// Fraction of the run done, for the progress bar.
    fn fraction(&self, system: &System, next: u64) -> f64 {
        let sched = self.schedule.position(system);
        (sched.max(next.saturating_sub(1) as f64) / self.last_sample as f64).min(1.0)
    }
}

/// The template of the runs' progress bars.
const PROGRESS_TEMPLATE: &str = "{prefix:>12} [{bar:30}] {percent:>3}% {msg} ETA {eta}";

fn progress_bar(quiet: bool, len: u64, label: &str) -> Progress {
    Progress::new(quiet, len, label, PROGRESS_TEMPLATE)
}

/// The run's tables, written as the samples and cycles come: `timeseries.csv`, and for
/// oscillatory drives `cycles.csv` and `halfcycles.csv`. The first observer of every run.
struct Tables {
    timeseries: CsvTable,
    cycles: Option<CsvTable>,
    halfcycles: Option<CsvTable>,
}

impl Tables {
    /// Hand everything written so far to stable storage.
    fn sync(&self) -> Result<()> {
        self.timeseries.sync()?;
        for t in [&self.cycles, &self.halfcycles].into_iter().flatten() {
            t.sync()?;
        }
        Ok(())
    }

    /// The tables' lengths, for a checkpoint.
    fn bytes(&self) -> [u64; 3] {
        [
            self.timeseries.bytes(),
            self.cycles.as_ref().map_or(0, |t| t.bytes()),
            self.halfcycles.as_ref().map_or(0, |t| t.bytes()),
        ]
    }
}

impl Observer for Tables {
    fn sample(&mut self, _system: Evaluated<'_>, _index: u64, s: &Sample) -> Result<()> {
        self.timeseries.write(&TimeseriesRow::from(s))
    }

    fn cycle(&mut self, r: &CycleRecord<'_>) -> Result<()> {
        if let Some(t) = &mut self.cycles {
            t.write(&CycleRow::from(r))?;
        }
        if let Some(t) = &mut self.halfcycles {
            t.write(&HalfCycleRow::from(r))?;
        }
        Ok(())
    }
}

/// The run in progress.
struct Runner {
    preset: Preset,
    dir: PathBuf,
    plan: Plan,
    system: System,
    record: Option<PreparationRecord>,
    progress: RunProgress,
    sampler: Sampler,
    tables: Tables,
    observers: Vec<Box<dyn RunObserver>>,
}

impl Runner {
    /// Take the samples due at the current step (through the last one): the tables first,
    /// then the other observers.
    fn take_due(&mut self) -> Result<()> {
        let mut observers: Vec<&mut dyn Observer> = vec![&mut self.tables];
        observers.extend(self.observers.iter_mut().map(|o| &mut **o as &mut dyn Observer));
        self.sampler.take_due(&mut self.system, Some(self.plan.last_sample), &mut observers)?;
        let p = self.sampler.position();
        self.progress.next_sample = p.next_sample;
        self.progress.cycles_done = p.cycles_done;
        self.progress.forward_sign = p.forward_sign;
        Ok(())
    }

    fn checkpoint(&mut self) -> Result<()> {
        self.tables.sync()?;
        self.progress.csv_bytes = self.tables.bytes();
        // One atomic file: the state, its preparation record and the run's progress.
        let file = StateFile {
            state: self.system.to_state(),
            preparation: self.record.clone(),
            run: Some(serde_json::to_value(&self.progress)?),
        };
        state_file::save(&self.dir.join("checkpoint.bin"), &file)
    }

    /// Step and sample until the last sample; checkpoint on the wall clock.
    fn drive(&mut self, quiet: bool, threads: usize) -> Result<RunStats> {
        let start = Instant::now();
        let steps_before = self.progress.run_steps;
        let mut bar = progress_bar(quiet, 1000, "run");
        let mut last_checkpoint = Instant::now();
        let mut last_bar = Instant::now();
        let every = std::time::Duration::from_secs_f64(self.preset.run.checkpoint_secs);
        loop {
            self.take_due()?;
            if self.progress.next_sample > self.plan.last_sample {
                break;
            }
            if let Err(e) = self.system.step() {
                bar.finish_and_clear();
                return Err(self.fail(e.into()));
            }
            self.progress.run_steps += 1;
            self.progress.max_overlap_seen =
                self.progress.max_overlap_seen.max(self.system.max_overlap_ratio());
            if last_checkpoint.elapsed() >= every {
                self.checkpoint()?;
                last_checkpoint = Instant::now();
            }
            if last_bar.elapsed().as_millis() >= 200 {
                let frac = self.plan.fraction(&self.system, self.progress.next_sample);
                bar.set_position((1000.0 * frac) as u64);
                let steps = (self.progress.run_steps - steps_before) as f64;
                bar.set_message(format!(
                    "γ_acc {:.3}  {:.0} steps/s",
                    self.system.accumulated_strain(),
                    steps / start.elapsed().as_secs_f64()
                ));
                last_bar = Instant::now();
            }
        }
        bar.complete();
        for o in &mut self.observers {
            o.finish()?;
        }
        let wall = start.elapsed().as_secs_f64();
        Ok(RunStats { steps: self.progress.run_steps - steps_before, wall_secs: wall, threads })
    }

    /// Arm the step guards of `[run]`: overlaps above `max_overlap`, a wall gap outside
    /// [h0/r, r h0].
    fn arm_guards(&mut self) -> Result<()> {
        let r = &self.preset.run;
        let gap_range =
            self.progress.initial_gap.map(|h0| (h0 / r.max_gap_ratio, h0 * r.max_gap_ratio));
        let limit = r.overlap_limit(self.preset.contact.stiffness);
        self.system.set_guards(Guards { max_overlap_ratio: Some(limit), gap_range })?;
        Ok(())
    }

    /// A step failed: keep what was written (flush the tables, close the observers' files), save
    /// the state the failing step started from (finite, see [`System::step`]) to
    /// `failed-state.bin`, and say where everything is.
    fn fail(&mut self, error: anyhow::Error) -> anyhow::Error {
        let mut notes = Vec::new();
        if let Err(e) = self.tables.sync() {
            notes.push(format!("{e:#}"));
        }
        for o in &mut self.observers {
            if let Err(e) = o.finish() {
                notes.push(format!("{e:#}"));
            }
        }
        let path = self.dir.join("failed-state.bin");
        let saved = state_file::save(
            &path,
            &StateFile {
                state: self.system.to_state(),
                preparation: self.record.clone(),
                run: Some(serde_json::to_value(&self.progress).unwrap_or_default()),
            },
        );
        let mut message = format!(
            "the run stopped: {error:#}.\nThe files written so far are kept in {}",
            self.dir.display()
        );
        match saved {
            Ok(()) => message.push_str(&format!(
                "; the state the failing step started from (step {}) is in {}",
                self.system.steps(),
                path.display()
            )),
            Err(e) => message.push_str(&format!("; saving that state failed: {e:#}")),
        }
        let r = &self.preset.run;
        message.push_str(&format!(
            ".\nGuards: run.max_overlap = {}{}, run.max_gap_ratio = {}. A smaller integrator.dt, a \
             stiffer contact.stiffness or a gentler drive usually helps; a very soft scene may \
             need a larger run.max_overlap.",
            r.overlap_limit(self.preset.contact.stiffness),
            if r.max_overlap.is_none() {
                format!(" (default: min({OVERLAP_GUARD_CAP}, {OVERLAP_GUARD_FORCE} P/k_n))")
            } else {
                String::new()
            },
            r.max_gap_ratio
        ));
        for n in notes {
            message.push_str(&format!("\nalso: {n}"));
        }
        anyhow::anyhow!(message)
    }

    fn finish(&mut self, stats: RunStats) -> Result<()> {
        self.checkpoint()?;
        state_file::save(
            &self.dir.join("state.bin"),
            &StateFile {
                state: self.system.to_state(),
                preparation: self.record.clone(),
                run: None,
            },
        )?;
        let (steady, relaxation) = summary::analyse(&self.dir, &self.preset)?;
        let n = self.system.n_mobile() as f64;
        let margin = stability(&self.preset.model_params());
        let summary = json!({
            "preset": self.preset,
            "preparation": self.record,
            "steady": steady,
            "relaxation": relaxation,
            "run": {
                "steps": self.system.steps(),
                "accumulated_strain": self.system.accumulated_strain(),
                "samples": self.progress.next_sample,
                "cycles": self.progress.cycles_done,
                "wall_secs": stats.wall_secs,
                "particle_steps_per_sec": finite(n * stats.steps as f64 / stats.wall_secs),
                "threads": stats.threads,
                "max_overlap_seen": self.progress.max_overlap_seen,
                "overlap_limit": self.preset.run.overlap_limit(self.preset.contact.stiffness),
                "stability_margin": margin.margin,
                "max_stable_dt": margin.max_dt_over_t0,
            },
        });
        state_file::write_atomic(
            &self.dir.join("summary.json"),
            serde_json::to_string_pretty(&summary)?.as_bytes(),
        )?;
        Ok(())
    }
}

/// Throughput of a run.
#[derive(Clone, Copy, Debug)]
pub struct RunStats {
    /// Steps taken in this invocation.
    pub steps: u64,
    /// Wall-clock seconds of stepping.
    pub wall_secs: f64,
    /// Threads used.
    pub threads: usize,
}

fn files_present(dir: &Path) -> bool {
    ["timeseries.csv", "summary.json", "checkpoint.bin", "state.bin"]
        .iter()
        .any(|f| dir.join(f).exists())
}

/// Fail if `dir` already holds a run (nothing is ever overwritten).
pub fn check_fresh(dir: &Path) -> Result<()> {
    if files_present(dir) {
        bail!(
            "{} already holds a run; choose another --out, or continue it with --resume {}",
            dir.display(),
            dir.display()
        );
    }
    Ok(())
}

/// Start a run in a fresh directory.
pub fn start(req: RunRequest, observers: Vec<Box<dyn RunObserver>>) -> Result<RunStats> {
    check_fresh(&req.out)?;
    let mut bar = progress_bar(req.quiet, 1000, "prepare");
    let mut last = Instant::now();
    let mut on_progress = |p: &PrepProgress| {
        if last.elapsed().as_millis() >= 200 {
            let overall = (p.stage as f64 + p.fraction) / p.stages as f64;
            bar.set_position((1000.0 * overall) as u64);
            bar.set_message(format!("{} ({}/{})", p.label, p.stage + 1, p.stages));
            last = Instant::now();
        }
        true
    };
    let threads = req.threads;
    let cache = req.cache.clone();
    let preset = req.preset.clone();
    let (mut system, record) =
        super::with_pool(threads, || prepare(&preset, cache.as_deref(), &mut on_progress))??;
    bar.complete();
    std::fs::create_dir_all(&req.out).with_context(|| format!("creating {}", req.out.display()))?;
    state_file::write_atomic(&req.out.join("preset.toml"), req.preset.to_toml().as_bytes())?;
    state_file::save(
        &req.out.join("prepared.bin"),
        &StateFile { state: system.to_state(), preparation: record.clone(), run: None },
    )?;
    system.set_drive(req.preset.drive())?;
    system.reset_clock();
    let oscillatory = req.preset.drive.kind == DriveKind::Oscillatory;
    let plan = Plan::new(&req.preset);
    let tables = Tables {
        timeseries: CsvTable::create_for::<TimeseriesRow>(&req.out.join("timeseries.csv"))?,
        cycles: if oscillatory {
            Some(CsvTable::create_for::<CycleRow>(&req.out.join("cycles.csv"))?)
        } else {
            None
        },
        halfcycles: if oscillatory {
            Some(CsvTable::create_for::<HalfCycleRow>(&req.out.join("halfcycles.csv"))?)
        } else {
            None
        },
    };
    let sampler = Sampler::new(&req.preset, &system);
    let mut runner = Runner {
        plan,
        tables,
        sampler,
        preset: req.preset,
        dir: req.out,
        system,
        record,
        progress: RunProgress {
            next_sample: 0,
            cycles_done: 0,
            forward_sign: 1.0,
            csv_bytes: [0; 3],
            run_steps: 0,
            initial_gap: None,
            max_overlap_seen: 0.0,
        },
        observers,
    };
    runner.progress.initial_gap = runner.system.wall_gap();
    runner.arm_guards()?;
    runner.checkpoint()?;
    let quiet = req.quiet;
    let stats = super::with_pool(threads, || -> Result<RunStats> {
        let n = rayon::current_num_threads();
        let stats = runner.drive(quiet, n)?;
        runner.finish(stats)?;
        Ok(stats)
    })??;
    Ok(stats)
}

/// Continue a killed run from its last checkpoint.
pub fn resume(
    dir: &Path,
    threads: Option<usize>,
    quiet: bool,
    observers: Vec<Box<dyn RunObserver>>,
) -> Result<RunStats> {
    let text = std::fs::read_to_string(dir.join("preset.toml"))
        .with_context(|| format!("{} holds no run to resume (no preset.toml)", dir.display()))?;
    let preset = Preset::from_toml(&text, &[])
        .with_context(|| format!("in {}", dir.join("preset.toml").display()))?;
    let file = state_file::load(&dir.join("checkpoint.bin"))?;
    let progress: RunProgress =
        serde_json::from_value(file.run.clone().context("checkpoint.bin holds no run progress")?)
            .context("reading the run progress in checkpoint.bin")?;
    let system = System::from_state(file.state)?;
    let oscillatory = preset.drive.kind == DriveKind::Oscillatory;
    let timeseries =
        CsvTable::resume_for::<TimeseriesRow>(&dir.join("timeseries.csv"), progress.csv_bytes[0])?;
    let (cycles, halfcycles) = if oscillatory {
        (
            Some(CsvTable::resume_for::<CycleRow>(&dir.join("cycles.csv"), progress.csv_bytes[1])?),
            Some(CsvTable::resume_for::<HalfCycleRow>(
                &dir.join("halfcycles.csv"),
                progress.csv_bytes[2],
            )?),
        )
    } else {
        (None, None)
    };
    if timeseries.rows() != progress.next_sample {
        bail!(
            "timeseries.csv has {} rows but the checkpoint expects {}",
            timeseries.rows(),
            progress.next_sample
        );
    }
    let plan = Plan::new(&preset);
    // The cycle in progress: its samples are the last rows of timeseries.csv.
    let mut samples = Vec::new();
    if let Some(spc) = plan.schedule.samples_per_cycle() {
        let start = progress.cycles_done * spc;
        if progress.next_sample > start {
            let ts = summary::Table::read(&dir.join("timeseries.csv"))?;
            let columns: Vec<(&str, Vec<f64>)> =
                TimeseriesRow::COLUMNS.iter().map(|&c| (c, ts.column(c))).collect();
            for k in start as usize..progress.next_sample as usize {
                let column = |name: &str| {
                    let values = columns.iter().find(|(c, _)| *c == name).map(|(_, v)| v);
                    values.and_then(|v| v.get(k)).copied().unwrap_or(f64::NAN)
                };
                // The reading the run samples with (Sample::shear_stress).
                let row = TimeseriesRow::from_columns(column);
                samples.push(row.cycle_sample(preset.measure.shear_stress));
            }
        }
    }
    let position = SamplerPosition {
        next_sample: progress.next_sample,
        cycles_done: progress.cycles_done,
        forward_sign: progress.forward_sign,
    };
    let sampler = Sampler::resumed(&preset, &system, position, samples);
    let mut runner = Runner {
        plan,
        tables: Tables { timeseries, cycles, halfcycles },
        sampler,
        preset,
        dir: dir.to_path_buf(),
        system,
        record: file.preparation,
        progress,
        observers,
    };
    // A checkpoint from before the gap guard existed: guard against the gap at resumption.
    if runner.progress.initial_gap.is_none() {
        runner.progress.initial_gap = runner.system.wall_gap();
    }
    runner.arm_guards()?;
    let stats = super::with_pool(threads, || -> Result<RunStats> {
        let n = rayon::current_num_threads();
        let stats = runner.drive(quiet, n)?;
        runner.finish(stats)?;
        Ok(stats)
    })??;
    Ok(stats)
}
