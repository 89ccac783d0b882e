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
use super::summary::{self, CYCLES_HEADER, HALFCYCLES_HEADER, TIMESERIES_HEADER, finite};
use crate::core::preparation::{self, PreparationRecord, Progress as PrepProgress};
use crate::core::stability::stability;
use crate::core::{Guards, System};
use crate::io::state_file::{self, StateFile};
use crate::io::table::{Cell, CsvTable};
use crate::measure::asymmetry::{forward_sign, half_cycle_stress};
use crate::measure::cycle::{CycleAverages, CycleSample, cycle_averages};
use crate::measure::instant::{self, MeasureSet, Sample, Window};
use crate::measure::schedule::{CycleBuffer, SampleSchedule};
use crate::scene::preset::{
    DriveKind, OVERLAP_GUARD_CAP, OVERLAP_GUARD_FORCE, PreparationKind, Preset,
};
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Something that watches a run (frames, movies, recordings): called after every sample, after
/// every oscillation cycle, and when the run ends. Observers must not change the physics (they
/// may evaluate the current state, which changes nothing).
pub trait RunObserver: Send {
    /// A sample was taken (index k, its values).
    fn sample(&mut self, system: &mut System, index: u64, sample: &Sample) -> Result<()>;
    /// An oscillation period ended at sample `at`.
    fn cycle(&mut self, _index: u64, _at: &Sample, _averages: &CycleAverages) -> Result<()> {
        Ok(())
    }
    /// The run ended.
    fn finish(&mut self) -> Result<()>;
}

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
    rate_amplitude: f64,
    strain_amplitude: f64,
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
        Plan {
            schedule,
            last_sample,
            rate_amplitude: drive.shear_rate_amplitude(),
            strain_amplitude: drive.parameters().0.unwrap_or(0.0),
        }
    }

    /// Fraction of the run done, for the progress bar.
    fn fraction(&self, system: &System, next: u64) -> f64 {
        let sched = self.schedule.position(system);
        (sched.max(next.saturating_sub(1) as f64) / self.last_sample as f64).min(1.0)
    }
}

/// Prepare the starting state of a preset, using the cache if given.
pub fn prepare(
    preset: &Preset,
    cache: Option<&Path>,
    progress: &mut dyn FnMut(&PrepProgress) -> bool,
) -> Result<(System, Option<PreparationRecord>)> {
    let target = preset.model_params();
    if preset.preparation.kind == PreparationKind::Load {
        let path = preset.preparation.path.as_ref().context("preparation.path is required")?;
        let file = state_file::load(path)?;
        let [n, _, _] = file.state.counts;
        if n != preset.particles.count {
            bail!(
                "preparation.path {} holds {n} particles, but particles.count = {}",
                path.display(),
                preset.particles.count
            );
        }
        if file.state.params.aspect_ratio != target.aspect_ratio {
            bail!(
                "preparation.path {} has aspect ratio {}, but particles.aspect_ratio = {}",
                path.display(),
                file.state.params.aspect_ratio,
                target.aspect_ratio
            );
        }
        let mut system = System::from_state(file.state)?;
        system.set_params(target)?;
        system.set_drive(crate::core::Drive::None)?;
        system.reset_clock();
        return Ok((system, file.preparation));
    }
    let key = cache_key(preset);
    let cached = cache.map(|dir| dir.join(format!("prep-{key:016x}.state")));
    if let Some(file) = cached.as_deref().and_then(state_file::load_cached) {
        let system = System::from_state(file.state)?;
        return Ok((system, file.preparation));
    }
    let packing = preset.packing();
    let opts = preset.schedule();
    let (system, record) = match preset.preparation.kind {
        PreparationKind::Random => preparation::prepare_random(&target, &packing, &opts, progress)?,
        PreparationKind::Presheared => preparation::prepare_presheared(
            &target,
            &packing,
            preset.preparation.presheared_viscous_number,
            preset.preparation.presheared_strain,
            &opts,
            progress,
        )?,
        PreparationKind::Load => unreachable!("handled above"),
    };
    if let Some(path) = &cached {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        state_file::save(
            path,
            &StateFile { state: system.to_state(), preparation: Some(record.clone()), run: None },
        )?;
    }
    Ok((system, Some(record)))
}

/// FNV-1a hash of the parts of a preset that determine its preparation.
fn cache_key(preset: &Preset) -> u64 {
    let text = json!({
        "version": state_file::VERSION,
        "seed": preset.seed,
        "particles": preset.particles,
        "contact": preset.contact,
        "integrator": preset.integrator,
        "preparation": preset.preparation,
    })
    .to_string();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The template of the runs' progress bars.
const PROGRESS_TEMPLATE: &str = "{prefix:>12} [{bar:30}] {percent:>3}% {msg} ETA {eta}";

fn progress_bar(quiet: bool, len: u64, label: &str) -> Progress {
    Progress::new(quiet, len, label, PROGRESS_TEMPLATE)
}

/// The run in progress.
struct Runner {
    preset: Preset,
    dir: PathBuf,
    plan: Plan,
    set: MeasureSet,
    system: System,
    record: Option<PreparationRecord>,
    progress: RunProgress,
    timeseries: CsvTable,
    cycles: Option<CsvTable>,
    halfcycles: Option<CsvTable>,
    /// The cycle in progress (oscillatory drives).
    cycle_buffer: Option<CycleBuffer>,
    observers: Vec<Box<dyn RunObserver>>,
}

impl Runner {
    fn window(&self) -> Window {
        Window::new(&self.system, self.preset.measure.wall_exclusion)
    }

    fn take_sample(&mut self) -> Result<()> {
        let window = self.window();
        let s = instant::sample(&mut self.system, &window, self.set);
        let k = self.progress.next_sample;
        if k == 0 {
            self.progress.forward_sign = forward_sign(s.mean_angle_deg);
        }
        self.timeseries.write_row(&[
            Cell::Int(s.step),
            Cell::Float(s.time),
            Cell::Float(s.strain),
            Cell::Float(s.accumulated_strain),
            Cell::Float(s.shear_rate),
            Cell::Float(s.packing_fraction),
            Cell::Float(s.contact_number),
            Cell::Float(s.contact_number_nonrattler),
            Cell::Float(s.nematic_order),
            Cell::Float(s.mean_angle_deg),
            Cell::Float(s.stress.xx),
            Cell::Float(s.stress.xy),
            Cell::Float(s.stress.yy),
            Cell::Float(s.wall_gap),
            Cell::Float(s.stress.yx),
            Cell::Float(s.wall_shear.0),
            Cell::Float(s.wall_shear.1),
        ])?;
        for o in &mut self.observers {
            o.sample(&mut self.system, k, &s)?;
        }
        if let Some(buffer) = &mut self.cycle_buffer
            && buffer.push(k, CycleSample::of(&s)).is_some()
        {
            let (index, c) = self.close_cycle(s.accumulated_strain)?;
            for o in &mut self.observers {
                o.cycle(index, &s, &c)?;
            }
        }
        self.progress.next_sample += 1;
        Ok(())
    }

    /// Write the averages of the cycle just completed in `cycle_buffer`.
    fn close_cycle(&mut self, accumulated_strain: f64) -> Result<(u64, CycleAverages)> {
        let samples = self.cycle_buffer.as_ref().map_or(&[][..], |b| b.samples());
        let c = cycle_averages(samples, self.plan.rate_amplitude, self.plan.strain_amplitude);
        let index = self.progress.cycles_done;
        if let Some(t) = &mut self.cycles {
            t.write_row(&[
                Cell::Int(index),
                Cell::Float(accumulated_strain),
                Cell::Float(c.viscous_number),
                Cell::Float(c.mu_prime),
                Cell::Float(c.mu_double_prime),
                Cell::Float(c.mu_abs),
                Cell::Float(c.eta_prime),
                Cell::Float(c.eta_double_prime),
                Cell::Float(c.eta_abs),
                Cell::Float(c.packing_fraction),
                Cell::Float(c.contact_number),
                Cell::Float(c.nematic_order),
            ])?;
        }
        if let Some(t) = &mut self.halfcycles {
            let h = half_cycle_stress(&samples[1..], self.progress.forward_sign);
            t.write_row(&[
                Cell::Int(index),
                Cell::Float(accumulated_strain),
                Cell::Float(h.forward),
                Cell::Float(h.backward),
                Cell::Float(h.asymmetry),
            ])?;
        }
        self.progress.cycles_done += 1;
        Ok((index, c))
    }

    fn checkpoint(&mut self) -> Result<()> {
        self.timeseries.sync()?;
        for t in [&self.cycles, &self.halfcycles].into_iter().flatten() {
            t.sync()?;
        }
        self.progress.csv_bytes = [
            self.timeseries.bytes(),
            self.cycles.as_ref().map_or(0, |t| t.bytes()),
            self.halfcycles.as_ref().map_or(0, |t| t.bytes()),
        ];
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
            while self.progress.next_sample <= self.plan.last_sample
                && self.plan.schedule.due(&self.system, self.progress.next_sample)
            {
                self.take_sample()?;
            }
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
        if let Err(e) = self.timeseries.sync() {
            notes.push(format!("timeseries.csv: {e:#}"));
        }
        for t in [&self.cycles, &self.halfcycles].into_iter().flatten() {
            if let Err(e) = t.sync() {
                notes.push(format!("{e:#}"));
            }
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
    let mut runner = Runner {
        plan,
        set: preset.measure.measure_set(),
        timeseries: CsvTable::create(&req.out.join("timeseries.csv"), TIMESERIES_HEADER)?,
        cycles: if oscillatory {
            Some(CsvTable::create(&req.out.join("cycles.csv"), CYCLES_HEADER)?)
        } else {
            None
        },
        halfcycles: if oscillatory {
            Some(CsvTable::create(&req.out.join("halfcycles.csv"), HALFCYCLES_HEADER)?)
        } else {
            None
        },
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
        cycle_buffer: plan.schedule.samples_per_cycle().map(CycleBuffer::new),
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
        CsvTable::resume(&dir.join("timeseries.csv"), TIMESERIES_HEADER, progress.csv_bytes[0])?;
    let (cycles, halfcycles) = if oscillatory {
        (
            Some(CsvTable::resume(&dir.join("cycles.csv"), CYCLES_HEADER, progress.csv_bytes[1])?),
            Some(CsvTable::resume(
                &dir.join("halfcycles.csv"),
                HALFCYCLES_HEADER,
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
    let mut cycle_buffer = None;
    if let Some(spc) = plan.schedule.samples_per_cycle() {
        let mut samples = Vec::new();
        let start = progress.cycles_done * spc;
        if progress.next_sample > start {
            let ts = summary::Table::read(&dir.join("timeseries.csv"))?;
            let col = |name: &str| ts.column(name);
            let (time, strain, rate, sxy, syx, phi, z, s2, theta) = (
                col("time"),
                col("strain"),
                col("shear_rate"),
                col("sigma_xy"),
                col("sigma_yx"),
                col("packing_fraction"),
                col("contact_number"),
                col("nematic_order"),
                col("mean_angle_deg"),
            );
            for k in start as usize..progress.next_sample as usize {
                samples.push(CycleSample {
                    time: time[k],
                    strain: strain[k],
                    shear_rate: rate[k],
                    // The reading the run samples with (Sample::shear_stress).
                    shear_stress: preset.measure.shear_stress.of(sxy[k], syx[k]),
                    packing_fraction: phi[k],
                    contact_number: z[k],
                    nematic_order: s2[k],
                    mean_angle_deg: theta[k],
                });
            }
        }
        cycle_buffer = Some(CycleBuffer::resumed(spc, start, samples));
    }
    let mut runner = Runner {
        plan,
        set: preset.measure.measure_set(),
        timeseries,
        cycles,
        halfcycles,
        preset,
        dir: dir.to_path_buf(),
        system,
        record: file.preparation,
        progress,
        cycle_buffer,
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
