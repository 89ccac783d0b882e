//! The viewer's worker protocol: the commands the UI sends to a simulation worker, the snapshots
//! the worker publishes back, and the latest-wins slot that carries them (the UI takes the newest
//! snapshot when it draws; older ones are dropped, so nothing queues up and neither side waits).
//!
//! No egui here: the protocol is tested without a window (`tests/it/viewer_protocol.rs`).

use crate::measure::frame::FrameSnapshot;
use crate::measure::relaxation::Relaxation;
use crate::scene::Preset;
use crate::scene::preset::PreparationKind;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// How fast the worker steps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Speed {
    /// This many steps per displayed frame (the worker waits for the UI to take each snapshot).
    StepsPerFrame(u32),
    /// Step continuously, publishing a snapshot about every display frame (16 ms).
    #[default]
    Fastest,
}

/// A command from the UI to a worker. Commands are applied between steps, in order.
#[derive(Clone, Debug)]
pub enum Command {
    /// Set the strain amplitude γ0 (oscillatory drives).
    SetStrainAmplitude(f64),
    /// Set the particle friction μp (0 is frictionless).
    SetFriction(f64),
    /// Set the viscous number J' (oscillatory) or J (steady).
    SetViscousNumber(f64),
    /// Rename the simulation (the label drawn above its scene).
    SetLabel(String),
    /// Stop stepping (snapshots keep coming when something changes).
    Pause,
    /// Step again.
    Resume,
    /// Take exactly one step (pauses first).
    Step,
    /// Go back to the prepared state of the given kind (preparing it first if needed); the live
    /// parameters stay as set.
    Reset {
        /// Random or pre-sheared.
        preparation: PreparationKind,
    },
    /// Replace the scene by a preset (prepares it; live parameters come from the preset).
    LoadPreset(Box<Preset>),
    /// Stepping speed.
    SetSpeed(Speed),
    /// Capture the force network with each frame.
    SetForces(bool),
    /// Log every sample's series (and every cycle's averages) to a Rerun recording.
    #[cfg(feature = "rrd")]
    StartRrd {
        /// The recording (shared by both workers of a comparison).
        recorder: crate::io::rrd::RrdRecorder,
        /// Entity prefix ("" or "frictional/").
        prefix: String,
    },
    /// Stop logging (and flush the recording).
    StopRrd,
    /// End the worker thread.
    Shutdown,
}

/// The parameters a user can change while the simulation runs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LiveParams {
    /// γ0 (None without an oscillatory drive).
    pub strain_amplitude: Option<f64>,
    /// μp.
    pub friction: f64,
    /// J' or J (None without a drive).
    pub viscous_number: Option<f64>,
}

/// What a worker is doing.
#[derive(Clone, Debug, PartialEq)]
pub enum WorkerStatus {
    /// Preparing a packing.
    Preparing {
        /// The preparation stage.
        label: String,
        /// Overall fraction done (0–1).
        fraction: f64,
    },
    /// Stepping.
    Running,
    /// Paused.
    Paused,
    /// Stopped on an error (the message says what happened).
    Failed(String),
}

/// The measured history of a run, for the live plots (grows by one point per sample).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct History {
    /// Accumulated strain γ_acc of each sample.
    pub accumulated_strain: Vec<f64>,
    /// Imposed strain γ(t) of each sample.
    pub strain: Vec<f64>,
    /// S2.
    pub nematic_order: Vec<f64>,
    /// θ_{e·ŷ}, degrees.
    pub mean_angle_deg: Vec<f64>,
    /// φ.
    pub packing_fraction: Vec<f64>,
    /// Z.
    pub contact_number: Vec<f64>,
    /// Shear stress ratio τ/P = −σ_xy/P.
    pub stress_ratio: Vec<f64>,
    /// Per completed cycle: (γ_acc at its end, shear-rate weighted S2).
    pub cycle_nematic_order: Vec<[f64; 2]>,
    /// Per completed cycle: (γ_acc at its end, mean θ of the cycle's samples).
    pub cycle_mean_angle: Vec<[f64; 2]>,
    /// Samples per oscillation cycle (for the Lissajous loop of the last cycles).
    pub samples_per_cycle: usize,
}

impl History {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.accumulated_strain.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.accumulated_strain.is_empty()
    }
}

/// Per-particle numbers the frame does not carry, for the hover readout.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParticleExtras {
    /// Largest δn/(b_i + b_j) over each particle's contacts (0 without contacts).
    pub max_overlap: Vec<f32>,
}

/// What a worker publishes: everything the UI draws for one simulation.
#[derive(Clone, Debug)]
pub struct Snapshot {
    /// Publication counter of this worker (increases by one per snapshot).
    pub seq: u64,
    /// What the worker is doing.
    pub status: WorkerStatus,
    /// The preset being run (its name and settings; live changes are in `params`).
    pub preset_name: String,
    /// "demo fidelity" note when the preset is not at the paper's settings.
    pub fidelity: Option<String>,
    /// Preparation of the current state.
    pub preparation: PreparationKind,
    /// Steps since the preparation.
    pub step: u64,
    /// Accumulated strain since the preparation.
    pub accumulated_strain: f64,
    /// The live parameters in force.
    pub params: LiveParams,
    /// Measured steps per second (wall clock).
    pub steps_per_sec: f64,
    /// The picture (None while preparing the first packing).
    pub frame: Option<Arc<FrameSnapshot>>,
    /// Hover numbers of `frame`'s particles.
    pub extras: Arc<ParticleExtras>,
    /// Plot series.
    pub history: Arc<History>,
    /// Fitted relaxation of the per-cycle S2, when it resolves.
    pub relaxation: Option<Relaxation>,
    /// Whether samples go to a Rerun recording.
    pub recording_rrd: bool,
}

/// A latest-wins mailbox: `publish` replaces what is there, `take` empties it.
#[derive(Debug)]
pub struct Slot<T> {
    inner: Arc<Mutex<Option<T>>>,
}

impl<T> Clone for Slot<T> {
    fn clone(&self) -> Self {
        Slot { inner: Arc::clone(&self.inner) }
    }
}

impl<T> Default for Slot<T> {
    fn default() -> Self {
        Slot { inner: Arc::new(Mutex::new(None)) }
    }
}

impl<T> Slot<T> {
    /// An empty slot.
    pub fn new() -> Self {
        Self::default()
    }

    /// Put `value` in, dropping any value not yet taken.
    pub fn publish(&self, value: T) {
        let mut guard = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        *guard = Some(value);
    }

    /// Take the newest value, if one came since the last take.
    pub fn take(&self) -> Option<T> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner()).take()
    }

    /// Whether a value is waiting.
    pub fn is_full(&self) -> bool {
        self.inner.lock().unwrap_or_else(|e| e.into_inner()).is_some()
    }
}

/// Where a screenshot or movie goes by default: `arrest-view-<what>-<n>.<ext>` in the working
/// directory, the first free n.
pub fn next_free_path(what: &str, ext: &str) -> PathBuf {
    (1..)
        .map(|n| PathBuf::from(format!("arrest-view-{what}-{n}.{ext}")))
        .find(|p| !p.exists())
        .unwrap_or_else(|| PathBuf::from(format!("arrest-view-{what}.{ext}")))
}
