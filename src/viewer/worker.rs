//! The simulation worker: one background thread per simulation that prepares a packing, steps
//! it, samples the measurements with `arrest run`'s driver ([`Sampler`]: the phase grid of
//! an oscillation, accumulated strain under steady shear), and publishes
//! [`Snapshot`]s into a latest-wins [`Slot`], calling the repaint hook after each. Commands come
//! in over a channel and are applied between steps; parameter changes go through the core's
//! single setter [`System::set_live`], so contact history is kept.
//!
//! The thread never waits on the UI except in "steps per frame" mode, where it does the next
//! batch of steps only once the UI has taken the previous snapshot.
//!
//! (Longer than ~600 lines because the worker's one state machine — prepare, run, apply
//! commands, publish — is one `impl`; its sampler observer lives in `history`.)

use super::history::HistoryObserver;
use super::protocol::{
    Command, History, LiveParams, ParticleExtras, Slot, Snapshot, Speed, WorkerStatus,
};
use crate::core::preparation::Progress as PrepProgress;
use crate::core::{LiveChange, System};
use crate::driver::{Sampler, fidelity_note, frame_info};
use crate::io::prepared::prepare;
use crate::measure::frame::{CaptureOptions, FrameSnapshot};
use crate::measure::instant::{self, Sample, Window};
use crate::measure::relaxation::Relaxation;
use crate::scene::Preset;
use crate::scene::preset::PreparationKind;
use anyhow::{Context, Result, anyhow};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender, TryRecvError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Publication interval when stepping as fast as possible.
const PUBLISH_EVERY: Duration = Duration::from_millis(16);

/// What a worker simulates.
#[derive(Clone, Debug)]
pub struct WorkerConfig {
    /// The scene.
    pub preset: Preset,
    /// Label drawn above the scene.
    pub label: String,
    /// Cache of prepared states (None: prepare every time).
    pub cache: Option<PathBuf>,
    /// Threads of the worker's rayon pool.
    pub threads: usize,
    /// Start paused.
    pub paused: bool,
    /// Stepping speed.
    pub speed: Speed,
}

impl WorkerConfig {
    /// A worker for `preset`, one thread, cached preparations under `.arrest-cache/`.
    pub fn new(preset: Preset, label: impl Into<String>) -> WorkerConfig {
        WorkerConfig {
            preset,
            label: label.into(),
            cache: Some(PathBuf::from(".arrest-cache")),
            threads: 1,
            paused: false,
            speed: Speed::Fastest,
        }
    }
}

/// The UI's end of a worker: send commands, take the newest snapshot. Dropping it stops the
/// thread.
pub struct WorkerHandle {
    tx: Sender<Command>,
    slot: Slot<Snapshot>,
    thread: Option<JoinHandle<()>>,
}

impl WorkerHandle {
    /// Start a worker thread; `repaint` is called after each published snapshot.
    pub fn spawn(
        config: WorkerConfig,
        repaint: impl Fn() + Send + 'static,
    ) -> Result<WorkerHandle> {
        let (tx, rx) = mpsc::channel();
        let slot = Slot::new();
        let out = slot.clone();
        let thread = std::thread::Builder::new()
            .name(format!("arrest-worker-{}", config.label))
            .spawn(move || {
                lower_priority();
                let threads = config.threads.max(1);
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build();
                let mut worker = Worker::new(config, rx, out, Box::new(repaint));
                match pool {
                    Ok(pool) => pool.install(|| worker.run()),
                    Err(e) => worker.fail(anyhow!("starting the worker's thread pool: {e}")),
                }
            })
            .context("starting a simulation thread")?;
        Ok(WorkerHandle { tx, slot, thread: Some(thread) })
    }

    /// Send a command (false if the worker has stopped).
    pub fn send(&self, command: Command) -> bool {
        self.tx.send(command).is_ok()
    }

    /// The newest snapshot published since the last call, if any.
    pub fn latest(&self) -> Option<Snapshot> {
        self.slot.take()
    }

    /// Wait (polling) until a snapshot satisfies `accept`, up to `timeout`. For tests and
    /// scripts; the UI never calls this.
    pub fn wait_for(
        &self,
        timeout: Duration,
        mut accept: impl FnMut(&Snapshot) -> bool,
    ) -> Option<Snapshot> {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            if let Some(s) = self.latest()
                && accept(&s)
            {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        None
    }
}

impl Drop for WorkerHandle {
    fn drop(&mut self) {
        let _ = self.tx.send(Command::Shutdown);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Give the simulation threads (this one and the pool it starts, which inherit it) the lowest
/// scheduling class, so that a busy simulation never delays the display: software renderers
/// such as lavapipe draw on the same cores, and an idle-class thread is preempted at once when
/// a UI or rasterizer thread wakes (a positive nice value only lowers its share, and a waking
/// thread may still wait out the worker's time slice). Falls back to nice 10.
// Two libc calls on the calling thread only; no memory is shared.
#[allow(unsafe_code)]
fn lower_priority() {
    #[cfg(target_os = "linux")]
    {
        #[repr(C)]
        struct SchedParam {
            sched_priority: std::ffi::c_int,
        }
        unsafe extern "C" {
            fn sched_setscheduler(
                pid: std::ffi::c_int,
                policy: std::ffi::c_int,
                param: *const SchedParam,
            ) -> std::ffi::c_int;
            fn setpriority(
                which: std::ffi::c_int,
                who: std::ffi::c_uint,
                prio: std::ffi::c_int,
            ) -> std::ffi::c_int;
        }
        const SCHED_IDLE: std::ffi::c_int = 5;
        let param = SchedParam { sched_priority: 0 };
        // SAFETY: pid 0 is the calling thread (scheduling policies are per thread on Linux);
        // `param` outlives the call, which only reads it.
        let idle = unsafe { sched_setscheduler(0, SCHED_IDLE, &param) } == 0;
        if !idle {
            // SAFETY: PRIO_PROCESS (0) with who = 0 sets the nice value of the calling thread;
            // it touches no memory.
            let _ = unsafe { setpriority(0, 0, 10) };
        }
    }
}

/// The thread's state.
struct Worker {
    preset: Preset,
    label: String,
    cache: Option<PathBuf>,
    rx: Receiver<Command>,
    slot: Slot<Snapshot>,
    repaint: Box<dyn Fn() + Send>,
    pending: VecDeque<Command>,
    /// Prepared states (drive set, clock at zero), per preparation kind.
    prepared: Vec<(PreparationKind, System)>,
    preparation: PreparationKind,
    system: Option<System>,
    live: LiveParams,
    paused: bool,
    speed: Speed,
    forces: bool,
    seq: u64,
    status: WorkerStatus,
    /// None until a system is set up.
    sampler: Option<Sampler>,
    /// The accumulated strain of the next frame logged to the recording.
    next_rrd_frame: f64,
    last_sample: Option<Sample>,
    history: Arc<History>,
    relaxation: Option<Relaxation>,
    frame: Option<Arc<FrameSnapshot>>,
    extras: Arc<ParticleExtras>,
    /// Whether the frame is older than the state.
    stale: bool,
    rate_clock: (Instant, u64),
    steps_per_sec: f64,
    #[cfg(feature = "rrd")]
    rrd: Option<(crate::io::rrd::RrdRecorder, String)>,
    /// Orientation colours of the recorded frames.
    #[cfg(feature = "rrd")]
    map: crate::render::colormap::OrientationMap,
}

fn live_of(preset: &Preset) -> LiveParams {
    use crate::scene::preset::DriveKind;
    let d = &preset.drive;
    LiveParams {
        strain_amplitude: (d.kind == DriveKind::Oscillatory).then_some(d.strain_amplitude),
        friction: preset.particles.friction,
        viscous_number: (d.kind != DriveKind::None).then_some(d.viscous_number),
    }
}

/// The live parameters as the simulation itself has them — what snapshots and frames report,
/// so that a change shows only once it has reached the system.
fn live_in(system: &System) -> LiveParams {
    let (strain_amplitude, viscous_number) = system.drive().drive.parameters();
    LiveParams { strain_amplitude, friction: system.params().friction, viscous_number }
}

impl Worker {
    fn new(
        config: WorkerConfig,
        rx: Receiver<Command>,
        slot: Slot<Snapshot>,
        repaint: Box<dyn Fn() + Send>,
    ) -> Worker {
        let live = live_of(&config.preset);
        Worker {
            preparation: config.preset.preparation.kind,
            preset: config.preset,
            label: config.label,
            cache: config.cache,
            rx,
            slot,
            repaint,
            pending: VecDeque::new(),
            prepared: Vec::new(),
            system: None,
            live,
            paused: config.paused,
            speed: config.speed,
            forces: false,
            seq: 0,
            status: WorkerStatus::Preparing { label: "starting".into(), fraction: 0.0 },
            sampler: None,
            next_rrd_frame: 0.0,
            last_sample: None,
            history: Arc::new(History::default()),
            relaxation: None,
            frame: None,
            extras: Arc::new(ParticleExtras::default()),
            stale: true,
            rate_clock: (Instant::now(), 0),
            steps_per_sec: 0.0,
            #[cfg(feature = "rrd")]
            rrd: None,
            #[cfg(feature = "rrd")]
            map: crate::render::colormap::OrientationMap::new(),
        }
    }

    fn fail(&mut self, e: anyhow::Error) {
        self.status = WorkerStatus::Failed(format!("{e:#}"));
        self.publish();
    }

    /// The thread's loop; returns on Shutdown or when the UI's end is gone.
    fn run(&mut self) {
        loop {
            match self.turn() {
                Ok(true) => {}
                Ok(false) => break,
                Err(e) => {
                    self.fail(e);
                    // Keep answering commands (reset, load) after a failure.
                    self.system = None;
                    match self.rx.recv() {
                        Ok(c) => self.pending.push_back(c),
                        Err(_) => break,
                    }
                }
            }
        }
        #[cfg(feature = "rrd")]
        if let Some((r, _)) = self.rrd.take() {
            let _ = r.finish();
        }
    }

    /// Next command: queued ones first, then the channel (Err: the UI is gone).
    fn next_command(&mut self) -> Result<Option<Command>, ()> {
        if let Some(c) = self.pending.pop_front() {
            return Ok(Some(c));
        }
        match self.rx.try_recv() {
            Ok(c) => Ok(Some(c)),
            Err(TryRecvError::Empty) => Ok(None),
            Err(TryRecvError::Disconnected) => Err(()),
        }
    }

    /// One turn of the loop: commands, then preparation, stepping or waiting. Ok(false) ends.
    fn turn(&mut self) -> Result<bool> {
        loop {
            match self.next_command() {
                Ok(Some(c)) => {
                    if !self.apply(c)? {
                        return Ok(false);
                    }
                }
                Ok(None) => break,
                Err(()) => return Ok(false),
            }
        }
        if matches!(self.status, WorkerStatus::Failed(_)) {
            return match self.rx.recv() {
                Ok(c) => {
                    self.pending.push_back(c);
                    Ok(true)
                }
                Err(_) => Ok(false),
            };
        }
        if self.system.is_none() {
            return self.restore(self.preparation);
        }
        if self.paused {
            self.status = WorkerStatus::Paused;
            if self.stale {
                self.publish();
            }
            return self.wait_command(Duration::from_millis(100));
        }
        self.status = WorkerStatus::Running;
        match self.speed {
            Speed::StepsPerFrame(n) => {
                if self.slot.is_full() {
                    return self.wait_command(Duration::from_millis(2));
                }
                for _ in 0..n.max(1) {
                    self.step_once()?;
                }
                self.publish();
            }
            Speed::Fastest => {
                let start = Instant::now();
                while start.elapsed() < PUBLISH_EVERY {
                    self.step_once()?;
                    if !self.pending.is_empty() {
                        break;
                    }
                    // Apply commands at once, so that the snapshot below shows them.
                    match self.rx.try_recv() {
                        Ok(c) => {
                            if !self.apply(c)? {
                                return Ok(false);
                            }
                            break;
                        }
                        Err(TryRecvError::Empty) => {}
                        Err(TryRecvError::Disconnected) => return Ok(false),
                    }
                }
                self.publish();
            }
        }
        Ok(true)
    }

    fn wait_command(&mut self, timeout: Duration) -> Result<bool> {
        match self.rx.recv_timeout(timeout) {
            Ok(c) => {
                self.pending.push_back(c);
                Ok(true)
            }
            Err(RecvTimeoutError::Timeout) => Ok(true),
            Err(RecvTimeoutError::Disconnected) => Ok(false),
        }
    }

    /// Apply one command. Ok(false): shut down.
    fn apply(&mut self, command: Command) -> Result<bool> {
        match command {
            Command::SetStrainAmplitude(g) => {
                self.set_live(LiveChange { strain_amplitude: Some(g), ..Default::default() })?
            }
            Command::SetFriction(mu) => {
                self.set_live(LiveChange { friction: Some(mu), ..Default::default() })?
            }
            Command::SetLabel(label) => {
                self.label = label;
                self.stale = true;
                if self.paused {
                    self.publish();
                }
            }
            Command::SetViscousNumber(j) => {
                self.set_live(LiveChange { viscous_number: Some(j), ..Default::default() })?
            }
            Command::Pause => {
                self.paused = true;
                self.status = WorkerStatus::Paused;
                self.stale = true;
            }
            Command::Resume => {
                self.paused = false;
                self.status = WorkerStatus::Running;
            }
            Command::Step => {
                self.paused = true;
                self.status = WorkerStatus::Paused;
                if self.system.is_some() {
                    self.step_once()?;
                }
                self.publish();
            }
            Command::Reset { preparation } => {
                if preparation == PreparationKind::Load {
                    return Err(anyhow!("reset: a viewer preparation is random or pre-sheared"));
                }
                self.restore(preparation)?;
            }
            Command::LoadPreset(preset) => {
                self.preset = *preset;
                self.live = live_of(&self.preset);
                self.prepared.clear();
                self.preparation = self.preset.preparation.kind;
                self.system = None;
                self.frame = None;
                self.status = WorkerStatus::Preparing { label: "starting".into(), fraction: 0.0 };
            }
            Command::SetSpeed(s) => self.speed = s,
            Command::SetForces(on) => {
                self.forces = on;
                self.stale = true;
                if self.paused {
                    self.publish();
                }
            }
            #[cfg(feature = "rrd")]
            Command::StartRrd { recorder, prefix } => {
                self.rrd = Some((recorder, prefix));
                self.stale = true;
            }
            Command::StopRrd => {
                #[cfg(feature = "rrd")]
                if let Some((r, _)) = self.rrd.take() {
                    r.finish()?;
                }
                self.stale = true;
            }
            Command::Shutdown => return Ok(false),
        }
        Ok(true)
    }

    fn set_live(&mut self, change: LiveChange) -> Result<()> {
        if let Some(system) = &mut self.system {
            let drive_changed =
                change.strain_amplitude.is_some() || change.viscous_number.is_some();
            system.set_live(change).context("changing a parameter")?;
            if drive_changed && let Some(sampler) = &mut self.sampler {
                sampler.drive_changed();
            }
        }
        if let Some(g) = change.strain_amplitude {
            self.live.strain_amplitude = Some(g);
        }
        if let Some(mu) = change.friction {
            self.live.friction = mu;
        }
        if let Some(j) = change.viscous_number {
            self.live.viscous_number = Some(j);
        }
        self.stale = true;
        if self.paused {
            self.publish();
        }
        Ok(())
    }

    /// Go to the prepared state of `kind`, preparing it if it is not at hand, then apply the
    /// live parameters and restart the history.
    fn restore(&mut self, kind: PreparationKind) -> Result<bool> {
        if !self.prepared.iter().any(|(k, _)| *k == kind) {
            let mut preset = self.preset.clone();
            preset.preparation.kind = kind;
            match self.prepare(&preset)? {
                Some(system) => self.prepared.push((kind, system)),
                None => return Ok(true), // cancelled by a command; it is queued
            }
        }
        let system = self
            .prepared
            .iter()
            .find(|(k, _)| *k == kind)
            .map(|(_, s)| s.clone())
            .context("the prepared state went missing")?;
        self.preparation = kind;
        self.system = Some(system);
        self.stale = true;
        let live = self.live;
        let change = LiveChange {
            strain_amplitude: live.strain_amplitude,
            friction: Some(live.friction),
            viscous_number: live.viscous_number,
        };
        if let Some(system) = &mut self.system {
            system.set_live(change).context("applying the live parameters")?;
            self.sampler = Some(Sampler::new(&self.preset, system));
            self.next_rrd_frame = system.accumulated_strain();
        }
        let per_cycle = self.sampler.as_ref().and_then(|s| s.schedule().samples_per_cycle());
        self.history = Arc::new(History {
            samples_per_cycle: per_cycle.unwrap_or(0) as usize,
            ..Default::default()
        });
        self.relaxation = None;
        self.rate_clock = (Instant::now(), 0);
        self.status = if self.paused { WorkerStatus::Paused } else { WorkerStatus::Running };
        self.take_due_samples()?;
        self.publish();
        Ok(true)
    }

    /// Prepare `preset`'s packing (cached), publishing progress; None if a command cancelled it.
    fn prepare(&mut self, preset: &Preset) -> Result<Option<System>> {
        let base = self.snapshot_base();
        let rx = &self.rx;
        let pending = &mut self.pending;
        let slot = &self.slot;
        let repaint = &self.repaint;
        let mut seq = self.seq;
        let mut last = Instant::now() - Duration::from_secs(1);
        let mut cancelled = false;
        let mut on_progress = |p: &PrepProgress| {
            loop {
                match rx.try_recv() {
                    Ok(c) => {
                        let cancels = matches!(c, Command::LoadPreset(_) | Command::Shutdown);
                        pending.push_back(c);
                        if cancels {
                            cancelled = true;
                            return false;
                        }
                    }
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => {
                        cancelled = true;
                        return false;
                    }
                }
            }
            if last.elapsed() >= Duration::from_millis(100) {
                let mut s = base.clone();
                seq += 1;
                s.seq = seq;
                s.status = WorkerStatus::Preparing {
                    label: p.label.to_string(),
                    fraction: ((p.stage as f64 + p.fraction) / p.stages.max(1) as f64).min(1.0),
                };
                slot.publish(s);
                repaint();
                last = Instant::now();
            }
            true
        };
        let result = prepare(preset, self.cache.as_deref(), &mut on_progress);
        self.seq = seq;
        match result {
            Ok((mut system, _)) => {
                system.set_drive(preset.drive()).context("setting the drive")?;
                system.reset_clock();
                Ok(Some(system))
            }
            Err(_) if cancelled => Ok(None),
            Err(e) => Err(e.context(format!("preparing {}", preset.name))),
        }
    }

    fn step_once(&mut self) -> Result<()> {
        let Some(system) = &mut self.system else { return Ok(()) };
        system.step().with_context(|| format!("at step {}", system.steps()))?;
        self.stale = true;
        self.take_due_samples()
    }

    fn take_due_samples(&mut self) -> Result<()> {
        let (Some(system), Some(sampler)) = (&mut self.system, &mut self.sampler) else {
            return Ok(());
        };
        let mut observer = HistoryObserver {
            preset: &self.preset,
            label: &self.label,
            history: &mut self.history,
            relaxation: &mut self.relaxation,
            last_sample: &mut self.last_sample,
            next_rrd_frame: &mut self.next_rrd_frame,
            #[cfg(feature = "rrd")]
            rrd: &self.rrd,
            #[cfg(feature = "rrd")]
            map: &self.map,
        };
        sampler.take_due(system, None, &mut [&mut observer])?;
        Ok(())
    }

    /// A snapshot without a new frame (for progress while preparing).
    fn snapshot_base(&self) -> Snapshot {
        let (step, acc) =
            self.system.as_ref().map_or((0, 0.0), |s| (s.steps(), s.accumulated_strain()));
        Snapshot {
            seq: self.seq,
            status: self.status.clone(),
            preset_name: self.preset.name.clone(),
            fidelity: fidelity_note(&self.preset),
            preparation: self.preparation,
            step,
            accumulated_strain: acc,
            params: self.system.as_ref().map_or(self.live, live_in),
            steps_per_sec: self.steps_per_sec,
            frame: self.frame.clone(),
            extras: Arc::clone(&self.extras),
            history: Arc::clone(&self.history),
            relaxation: self.relaxation,
            recording_rrd: self.recording_rrd(),
        }
    }

    fn recording_rrd(&self) -> bool {
        #[cfg(feature = "rrd")]
        return self.rrd.is_some();
        #[cfg(not(feature = "rrd"))]
        false
    }

    /// Capture the current state and publish it.
    fn publish(&mut self) {
        if let Some(system) = &mut self.system
            && (self.stale || self.frame.is_none())
        {
            let now = system.steps();
            let (t0, s0) = self.rate_clock;
            let dt = t0.elapsed().as_secs_f64();
            if dt >= 0.25 {
                self.steps_per_sec = now.saturating_sub(s0) as f64 / dt;
                self.rate_clock = (Instant::now(), now);
            }
            let ev = system.evaluated();
            let sample = self.last_sample.unwrap_or_else(|| {
                let w = Window::new(&ev, self.preset.measure.wall_exclusion);
                instant::sample(ev, &w, self.preset.measure.measure_set())
            });
            // The parameters as the system has them: a change shows once it has reached it.
            let info = frame_info(&self.preset, &self.label, &ev, &sample);
            let options = CaptureOptions { contacts: true, forces: self.forces };
            let frame = FrameSnapshot::capture(ev, options, info);
            let b = ev.minor_semi_axes();
            let mut max_overlap = vec![0.0f32; ev.n_total()];
            for c in ev.contacts() {
                let r = (c.overlap / (b[c.i] + b[c.j])) as f32;
                max_overlap[c.i] = max_overlap[c.i].max(r);
                max_overlap[c.j] = max_overlap[c.j].max(r);
            }
            self.frame = Some(Arc::new(frame));
            self.extras = Arc::new(ParticleExtras { max_overlap });
            self.stale = false;
        }
        self.seq += 1;
        let snapshot = self.snapshot_base();
        self.slot.publish(snapshot);
        (self.repaint)();
    }
}
