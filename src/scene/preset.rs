//! A scene preset: everything a run needs, as TOML.
//!
//! ```toml
//! name = "quick"
//! description = "…"
//! seed = 1
//! [particles]    count, aspect_ratio, polydispersity, friction
//! [model]        drag ("chwang-wu-minor-axis", the default | "as-printed" | "chwang-wu"): how
//!                drag and torque depend on particle size;
//!                fluid_rotation ("vorticity" | "as-printed"): the sign of ω_f;
//!                fluid_dilation ("none", the default | "affine"): the fluid's y-velocity
//! [contact]      stiffness (k_n/P), tangential_ratio (k_t/k_n)
//! [integrator]   method ("heun" | "euler"), dt (δt/t0), skin (d̄; default [`DEFAULT_SKIN`])
//! [preparation]  kind ("random" | "presheared" | "load"), presheared_viscous_number,
//!                presheared_window, presheared_max_strain (the pre-shear runs until S2 and θ
//!                stop drifting over the last window), presheared_strain (a fixed strain
//!                instead, the first plan's rule), path, compression_stiffness,
//!                preshear_stiffness (default: the target), resettle_stiffness (of the
//!                settling after the pre-shear; default: 10³, or the pre-shear's if softer),
//!                compression_max_time,
//!                stage_max_time, settle_max_time (caps, in f̄ t0: t0 times the drag law's mean force factor)
//! [drive]        kind ("oscillatory" | "steady" | "none"), strain_amplitude, viscous_number
//! [run]          strain (accumulated strain to run), time (for drive "none"), checkpoint_secs,
//!                max_overlap (guard on δn/d; default min(0.5, 1000 P/k_n)), max_gap_ratio (guard on
//!                the wall gap)
//! [measure]      samples_per_cycle, sample_every, wall_exclusion (d̄), steady_after,
//!                shear_stress ("symmetric" | "xy" | "yx")
//! [output]       png, mp4, rrd, dump (extended XYZ), frame_every, frames_per_cycle, size, colour,
//!                forces, fps
//! ```
//!
//! Unknown keys and wrong types are rejected by the parser (with line and column); values out of
//! range by [`Preset::validate`], which names the key, the value and the allowed range.
//!
//! (Longer than ~600 lines because every section's fields, defaults and range checks sit
//! together, so a key and its allowed range are read in one place.)

use crate::core::params::{DEFAULT_SKIN, DragLaw, FluidDilation, FluidRotation, MAX_ASPECT_RATIO};
use crate::core::preparation::{PackingSpec, PreshearStop, ScheduleOptions};
use crate::core::{Drive, Integrator, ModelParams};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::PathBuf;

/// Why a preset was rejected.
#[derive(Debug, Clone, PartialEq)]
pub enum PresetError {
    /// The TOML did not parse or did not match the schema (the message has line and column).
    Parse(String),
    /// A value is out of range.
    Invalid {
        /// Dotted key, e.g. `particles.friction`.
        key: String,
        /// The value as written.
        value: String,
        /// The allowed range, in words.
        allowed: String,
    },
    /// A `--set` override is malformed.
    Override(String),
}

impl fmt::Display for PresetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PresetError::Parse(msg) => write!(f, "{msg}"),
            PresetError::Invalid { key, value, allowed } => {
                write!(f, "invalid value for `{key}`: {value} (allowed: {allowed})")
            }
            PresetError::Override(msg) => write!(f, "{msg}"),
        }
    }
}

impl std::error::Error for PresetError {}

/// `[particles]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ParticlesSection {
    /// Number of mobile particles N (≥ 1).
    pub count: usize,
    /// Aspect ratio α = a/b (1 ≤ α ≤ 10).
    pub aspect_ratio: f64,
    /// Polydispersity p of the major semi-axis (0 ≤ p < 1).
    pub polydispersity: f64,
    /// Particle friction μp (≥ 0).
    pub friction: f64,
}

impl Default for ParticlesSection {
    fn default() -> Self {
        ParticlesSection { count: 1000, aspect_ratio: 3.0, polydispersity: 0.5, friction: 0.4 }
    }
}

/// `[model]`: choices where the paper's text leaves room (docs/MODEL-NOTES.md).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelSection {
    /// How drag and torque depend on particle size: "chwang-wu-minor-axis" (the default,
    /// MODEL.md), "as-printed" (the paper's formulas without a length) or "chwang-wu".
    pub drag: DragLaw,
    /// Which way the fluid turns: "vorticity" (ω_f = −γ̇/2, MODEL.md) or "as-printed" (+γ̇/2).
    pub fluid_rotation: FluidRotation,
    /// The fluid's y-velocity: "none" (the default, MODEL.md) or "affine" (u_f,y = (ẏ_w/h) y, a
    /// device for reaching a steady state at high J; docs/MODEL-NOTES.md). Like every model key
    /// it holds for the preparation's stages too.
    #[serde(skip_serializing_if = "FluidDilation::is_none")]
    pub fluid_dilation: FluidDilation,
}

/// `[contact]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactSection {
    /// k_n/P.
    pub stiffness: f64,
    /// k_t/k_n.
    pub tangential_ratio: f64,
}

impl Default for ContactSection {
    fn default() -> Self {
        ContactSection { stiffness: 3e4, tangential_ratio: 0.5 }
    }
}

/// `[integrator]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IntegratorSection {
    /// "heun" or "euler".
    pub method: Integrator,
    /// δt in units of t0.
    pub dt: f64,
    /// Verlet skin in d̄.
    pub skin: f64,
}

impl Default for IntegratorSection {
    fn default() -> Self {
        IntegratorSection { method: Integrator::Heun, dt: 0.1, skin: DEFAULT_SKIN }
    }
}

/// How the starting state is made.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PreparationKind {
    /// Random placement, compressed under P.
    Random,
    /// Random, then steady shear, stopped and settled.
    Presheared,
    /// A state file.
    Load,
}

/// `[preparation]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PreparationSection {
    /// random, presheared or load.
    pub kind: PreparationKind,
    /// J of the pre-shear.
    pub presheared_viscous_number: f64,
    /// A fixed accumulated strain of the pre-shear; unset (the default), the pre-shear runs
    /// until S2 and θ stop drifting (docs/MODEL.md: "until steady state").
    pub presheared_strain: Option<f64>,
    /// Strain window of the pre-shear's no-drift test on S2 and θ (also its least strain).
    pub presheared_window: f64,
    /// Cap of the pre-shear's strain when it runs until steady.
    pub presheared_max_strain: f64,
    /// State file for kind = "load".
    pub path: Option<PathBuf>,
    /// k_n/P of the dilute compression stage.
    pub compression_stiffness: f64,
    /// k_n/P of the pre-shear stage; unset (the default), the target stiffness.
    pub preshear_stiffness: Option<f64>,
    /// k_n/P of the settling after the pre-shear; unset, [`ScheduleOptions`]'s default
    /// ([`crate::core::preparation::DEFAULT_RESETTLE_STIFFNESS`]; the pre-shear's if softer).
    pub resettle_stiffness: Option<f64>,
    /// Cap of the dilute compression stage, in f̄ t0 (t0 of its stiffness).
    pub compression_max_time: f64,
    /// Cap of each intermediate (soft) stage, in f̄ t0.
    pub stage_max_time: f64,
    /// Cap of the final settling at the target stiffness, in f̄ t0.
    pub settle_max_time: f64,
}

impl Default for PreparationSection {
    fn default() -> Self {
        let o = ScheduleOptions::default();
        PreparationSection {
            kind: PreparationKind::Random,
            presheared_viscous_number: 0.1,
            presheared_strain: None,
            presheared_window: 10.0,
            presheared_max_strain: 100.0,
            path: None,
            compression_stiffness: o.compression_stiffness,
            preshear_stiffness: None,
            resettle_stiffness: None,
            compression_max_time: o.compression_max_time_t0,
            stage_max_time: o.stage_max_time_t0,
            settle_max_time: o.settle_max_time_t0,
        }
    }
}

/// Kind of drive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DriveKind {
    /// Oscillatory shear.
    Oscillatory,
    /// Steady shear.
    Steady,
    /// No shear.
    None,
}

/// `[drive]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriveSection {
    /// oscillatory, steady or none.
    pub kind: DriveKind,
    /// γ0 (oscillatory).
    pub strain_amplitude: f64,
    /// J (steady) or J' (oscillatory).
    pub viscous_number: f64,
}

impl Default for DriveSection {
    fn default() -> Self {
        DriveSection { kind: DriveKind::Oscillatory, strain_amplitude: 0.1, viscous_number: 0.1 }
    }
}

/// `[run]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSection {
    /// Accumulated strain to run (sheared drives).
    pub strain: f64,
    /// Time to run, in η_f/P (drive "none").
    pub time: f64,
    /// Wall-clock seconds between checkpoints.
    pub checkpoint_secs: f64,
    /// Guard: the run stops if any contact overlaps by more than this δn/d (d = b_i + b_j).
    /// Unset: [`RunSection::overlap_limit`] scales it with the expected overlap P/k_n.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_overlap: Option<f64>,
    /// Guard: the run stops if the wall gap leaves [h0/r, r h0] (h0 at the start of the run).
    pub max_gap_ratio: f64,
}

impl Default for RunSection {
    fn default() -> Self {
        RunSection {
            strain: 20.0,
            time: 100.0,
            checkpoint_secs: 60.0,
            max_overlap: None,
            max_gap_ratio: 2.0,
        }
    }
}

/// The default overlap guard is a multiple of the expected overlap P/k_n, capped:
/// δn/d ≤ min(0.5, 1000 P/k_n). The guard is there to catch a numerical failure, which grows
/// overlaps without bound and trips any such limit within a few steps; it must not stop a run on
/// a resolved physical state. Sheared force chains carry up to ~100 P d̄ while a packing dilates
/// from rest (docs/MODEL-NOTES.md, "Starting shear": at k_n/P = 10³, seed 7, δn/d peaks at 0.06
/// for J = 0.1 and 0.23 for J = 1, the same with δt halved), so a fixed δn/d limit stops soft
/// scenes while being loose for stiff ones. How deep contacts got is a question of the model's
/// accuracy, reported as `run.max_overlap_seen` in summary.json. In force units: the default
/// stops a run when a contact carries more than 1000 P (b_i + b_j).
pub const OVERLAP_GUARD_FORCE: f64 = 1000.0;
/// The cap of the default overlap guard (δn/d): half of b_i + b_j, where two ellipses side by
/// side overlap by a quarter of their combined width.
pub const OVERLAP_GUARD_CAP: f64 = 0.5;

impl RunSection {
    /// The overlap guard δn/(b_i + b_j) of a scene with contact stiffness k_n/P:
    /// `max_overlap` if set, otherwise min(0.5, 1000 P/k_n).
    pub fn overlap_limit(&self, stiffness: f64) -> f64 {
        self.max_overlap.unwrap_or((OVERLAP_GUARD_FORCE / stiffness).min(OVERLAP_GUARD_CAP))
    }
}

/// `[measure]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeasureSection {
    /// Samples per oscillation period (oscillatory drives; docs/MODEL.md: 60).
    pub samples_per_cycle: u32,
    /// Accumulated strain between samples (steady shear), or time between samples (no drive).
    pub sample_every: f64,
    /// Width of the excluded layers at each wall, in d̄ (docs/MODEL.md: 5).
    pub wall_exclusion: f64,
    /// Steady averages use the run after this accumulated strain (docs/MODEL.md: 10).
    pub steady_after: f64,
    /// Which element of the contact stress is the shear stress τ: "symmetric" (default),
    /// "xy" (docs/MODEL.md) or "yx" (docs/MODEL-NOTES.md, "Which shear stress").
    pub shear_stress: crate::measure::instant::ShearStress,
}

impl MeasureSection {
    /// The measurements a run or the viewer takes: everything, with this section's reading of
    /// the shear stress.
    pub fn measure_set(&self) -> crate::measure::instant::MeasureSet {
        crate::measure::instant::MeasureSet {
            shear_stress: self.shear_stress,
            ..crate::measure::instant::MeasureSet::ALL
        }
    }
}

impl Default for MeasureSection {
    fn default() -> Self {
        MeasureSection {
            samples_per_cycle: 60,
            sample_every: 0.02,
            wall_exclusion: 5.0,
            steady_after: 10.0,
            shear_stress: crate::measure::instant::ShearStress::Symmetric,
        }
    }
}

/// `[output]`: pictures and recordings (the same names as the `arrest run` flags).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSection {
    /// Directory of numbered PNG frames.
    pub png: Option<PathBuf>,
    /// MP4 movie.
    pub mp4: Option<PathBuf>,
    /// Rerun recording.
    pub rrd: Option<PathBuf>,
    /// Extended-XYZ trajectory (OVITO), one frame per picture frame.
    pub dump: Option<PathBuf>,
    /// Accumulated strain between frames.
    pub frame_every: Option<f64>,
    /// Frames per oscillation period (instead of `frame_every`).
    pub frames_per_cycle: Option<u32>,
    /// Frame size "WxH".
    pub size: Option<String>,
    /// Colour by "orientation", "contacts" or "none".
    pub colour: Option<ColourMode>,
    /// Draw the force network.
    pub forces: Option<bool>,
    /// Movie frame rate.
    pub fps: Option<u32>,
}

/// A scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    /// Short name.
    pub name: String,
    /// What the scene shows.
    #[serde(default)]
    pub description: String,
    /// Seed of the random preparation.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Particles.
    #[serde(default)]
    pub particles: ParticlesSection,
    /// Model choices where the paper is ambiguous (docs/MODEL-NOTES.md). Always written out, so
    /// that a recorded preset names the model it ran whatever the default of the binary.
    #[serde(default)]
    pub model: ModelSection,
    /// Contact law.
    #[serde(default)]
    pub contact: ContactSection,
    /// Integrator.
    #[serde(default)]
    pub integrator: IntegratorSection,
    /// Preparation.
    #[serde(default)]
    pub preparation: PreparationSection,
    /// Drive.
    #[serde(default)]
    pub drive: DriveSection,
    /// Run length.
    #[serde(default)]
    pub run: RunSection,
    /// Measurements.
    #[serde(default)]
    pub measure: MeasureSection,
    /// Outputs.
    #[serde(default)]
    pub output: OutputSection,
}

fn default_seed() -> u64 {
    1
}

fn invalid(key: &str, value: impl fmt::Display, allowed: &str) -> PresetError {
    PresetError::Invalid { key: key.into(), value: value.to_string(), allowed: allowed.into() }
}

fn require(ok: bool, key: &str, value: f64, allowed: &str) -> Result<(), PresetError> {
    if ok && value.is_finite() { Ok(()) } else { Err(invalid(key, value, allowed)) }
}

impl Preset {
    /// Parse TOML text (no validation of ranges).
    pub fn parse(text: &str) -> Result<Preset, PresetError> {
        toml::from_str(text).map_err(|e| PresetError::Parse(e.to_string().trim_end().to_string()))
    }

    /// Parse TOML text, apply `--set key=value` overrides, validate.
    pub fn from_toml(text: &str, overrides: &[String]) -> Result<Preset, PresetError> {
        let parse_error = |e: toml::de::Error| PresetError::Parse(e.to_string().trim_end().into());
        // Syntax, unknown keys and types of the file itself, with line and column.
        let mut table: toml::Table = toml::from_str(text).map_err(parse_error)?;
        let mut preset: Preset = toml::from_str(text).map_err(parse_error)?;
        if !overrides.is_empty() {
            for o in overrides {
                apply_override(&mut table, o)?;
            }
            preset = toml::Value::Table(table).try_into().map_err(|e: toml::de::Error| {
                PresetError::Override(format!("after --set: {}", e.to_string().trim_end()))
            })?;
        }
        preset.validate()?;
        Ok(preset)
    }

    /// Check every value against its allowed range.
    pub fn validate(&self) -> Result<(), PresetError> {
        let p = &self.particles;
        if p.count < 1 {
            return Err(invalid("particles.count", p.count, "an integer ≥ 1"));
        }
        require(
            (1.0..=MAX_ASPECT_RATIO).contains(&p.aspect_ratio),
            "particles.aspect_ratio",
            p.aspect_ratio,
            "1 ≤ α ≤ 10",
        )?;
        require(
            (0.0..1.0).contains(&p.polydispersity),
            "particles.polydispersity",
            p.polydispersity,
            "0 ≤ p < 1",
        )?;
        require(p.friction >= 0.0, "particles.friction", p.friction, "μp ≥ 0")?;
        let c = &self.contact;
        require(c.stiffness > 0.0, "contact.stiffness", c.stiffness, "k_n/P > 0")?;
        require(c.tangential_ratio > 0.0, "contact.tangential_ratio", c.tangential_ratio, "> 0")?;
        let i = &self.integrator;
        require(i.dt > 0.0, "integrator.dt", i.dt, "δt/t0 > 0")?;
        require(i.skin > 0.0, "integrator.skin", i.skin, "> 0 (in d̄)")?;
        let q = &self.preparation;
        match q.kind {
            PreparationKind::Presheared => {
                require(
                    q.presheared_viscous_number > 0.0,
                    "preparation.presheared_viscous_number",
                    q.presheared_viscous_number,
                    "J > 0",
                )?;
                if let Some(g) = q.presheared_strain {
                    require(g > 0.0 && g.is_finite(), "preparation.presheared_strain", g, "> 0")?;
                } else {
                    let w = q.presheared_window;
                    require(w > 0.0 && w.is_finite(), "preparation.presheared_window", w, "> 0")?;
                    require(
                        q.presheared_max_strain >= w && q.presheared_max_strain.is_finite(),
                        "preparation.presheared_max_strain",
                        q.presheared_max_strain,
                        "≥ preparation.presheared_window",
                    )?;
                }
            }
            PreparationKind::Load => {
                if q.path.is_none() {
                    return Err(invalid(
                        "preparation.path",
                        "(missing)",
                        "a state file path, required when preparation.kind = \"load\"",
                    ));
                }
            }
            PreparationKind::Random => {}
        }
        require(
            q.compression_stiffness > 0.0,
            "preparation.compression_stiffness",
            q.compression_stiffness,
            "> 0",
        )?;
        if let Some(k) = q.preshear_stiffness {
            require(k > 0.0, "preparation.preshear_stiffness", k, "> 0")?;
        }
        if let Some(k) = q.resettle_stiffness {
            require(k > 0.0, "preparation.resettle_stiffness", k, "> 0")?;
        }
        for (key, v) in [
            ("preparation.compression_max_time", q.compression_max_time),
            ("preparation.stage_max_time", q.stage_max_time),
            ("preparation.settle_max_time", q.settle_max_time),
        ] {
            require(v > 0.0, key, v, "> 0 (in units of f̄ t0)")?;
        }
        let d = &self.drive;
        match d.kind {
            DriveKind::Oscillatory => {
                require(
                    d.strain_amplitude > 0.0,
                    "drive.strain_amplitude",
                    d.strain_amplitude,
                    "γ0 > 0",
                )?;
                require(
                    d.viscous_number > 0.0,
                    "drive.viscous_number",
                    d.viscous_number,
                    "J' > 0",
                )?;
            }
            DriveKind::Steady => {
                require(d.viscous_number > 0.0, "drive.viscous_number", d.viscous_number, "J > 0")?;
            }
            DriveKind::None => {}
        }
        let r = &self.run;
        if d.kind == DriveKind::None {
            require(r.time > 0.0, "run.time", r.time, "> 0 (time units η_f/P)")?;
        } else {
            require(r.strain > 0.0, "run.strain", r.strain, "> 0 (accumulated strain)")?;
        }
        require(r.checkpoint_secs > 0.0, "run.checkpoint_secs", r.checkpoint_secs, "> 0")?;
        if let Some(v) = r.max_overlap {
            require(v > 0.0 && v <= 1.0, "run.max_overlap", v, "0 < δn/d ≤ 1")?;
        }
        require(r.max_gap_ratio > 1.0, "run.max_gap_ratio", r.max_gap_ratio, "> 1")?;
        let m = &self.measure;
        if m.samples_per_cycle < 4 {
            return Err(invalid(
                "measure.samples_per_cycle",
                m.samples_per_cycle,
                "an integer ≥ 4",
            ));
        }
        require(m.sample_every > 0.0, "measure.sample_every", m.sample_every, "> 0")?;
        require(m.wall_exclusion >= 0.0, "measure.wall_exclusion", m.wall_exclusion, "≥ 0 (in d̄)")?;
        require(m.steady_after >= 0.0, "measure.steady_after", m.steady_after, "≥ 0")?;
        if let Some(period) = self.drive().period() {
            let dt = self.model_params().dt_over_t0
                * crate::core::Derived::new(&self.model_params()).contact_time;
            let per_sample = period / m.samples_per_cycle as f64;
            if per_sample < dt {
                return Err(invalid(
                    "measure.samples_per_cycle",
                    m.samples_per_cycle,
                    &format!(
                        "at most {} here: a period of {period:.4e} must hold at least one step (δt = {dt:.3e}) per sample",
                        (period / dt).floor()
                    ),
                ));
            }
        }
        let o = &self.output;
        if let Some(e) = o.frame_every {
            require(e > 0.0, "output.frame_every", e, "> 0 (accumulated strain)")?;
        }
        if let Some(f) = o.frames_per_cycle
            && f < 1
        {
            return Err(invalid("output.frames_per_cycle", f, "an integer ≥ 1"));
        }
        if let Some(size) = &o.size {
            parse_size(size).map_err(|allowed| invalid("output.size", size, &allowed))?;
        }
        if let Some(fps) = o.fps
            && !(1..=240).contains(&fps)
        {
            return Err(invalid("output.fps", fps, "1–240"));
        }
        Ok(())
    }

    /// The core's model parameters.
    pub fn model_params(&self) -> ModelParams {
        ModelParams {
            aspect_ratio: self.particles.aspect_ratio,
            stiffness: self.contact.stiffness,
            tangential_ratio: self.contact.tangential_ratio,
            friction: self.particles.friction,
            integrator: self.integrator.method,
            dt_over_t0: self.integrator.dt,
            skin: self.integrator.skin,
            wall_drag_scale: 1.0,
            drag_law: self.model.drag,
            fluid_rotation: self.model.fluid_rotation,
            fluid_dilation: self.model.fluid_dilation,
        }
    }

    /// The packing spec of the preparation.
    pub fn packing(&self) -> PackingSpec {
        PackingSpec {
            count: self.particles.count,
            aspect_ratio: self.particles.aspect_ratio,
            polydispersity: self.particles.polydispersity,
            seed: self.seed,
        }
    }

    /// How the pre-shear ends.
    pub fn preshear_stop(&self) -> PreshearStop {
        let q = &self.preparation;
        match q.presheared_strain {
            Some(g) => PreshearStop::Strain(g),
            None => PreshearStop::Steady {
                window: q.presheared_window,
                max_strain: q.presheared_max_strain,
            },
        }
    }

    /// Schedule options of the preparation.
    pub fn schedule(&self) -> ScheduleOptions {
        let q = &self.preparation;
        // An unset stiffness is the schedule's own default: one source for it.
        let o = ScheduleOptions::default();
        ScheduleOptions {
            compression_stiffness: q.compression_stiffness,
            preshear_stiffness: q.preshear_stiffness.unwrap_or(o.preshear_stiffness),
            resettle_stiffness: q.resettle_stiffness.unwrap_or(o.resettle_stiffness),
            compression_max_time_t0: q.compression_max_time,
            stage_max_time_t0: q.stage_max_time,
            settle_max_time_t0: q.settle_max_time,
            ..ScheduleOptions::default()
        }
    }

    /// The core's drive.
    pub fn drive(&self) -> Drive {
        let d = &self.drive;
        match d.kind {
            DriveKind::Oscillatory => Drive::Oscillatory {
                strain_amplitude: d.strain_amplitude,
                viscous_number: d.viscous_number,
            },
            DriveKind::Steady => Drive::Steady { viscous_number: d.viscous_number },
            DriveKind::None => Drive::None,
        }
    }

    /// The preset as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }
}

/// Parse "WxH" (both 16–8192 and even, as H.264 yuv420p needs).
pub fn parse_size(text: &str) -> Result<(u32, u32), String> {
    let allowed = "\"WxH\" with even W and H between 16 and 8192, e.g. \"1280x720\"".to_string();
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(|| allowed.clone())?;
    let w: u32 = w.trim().parse().map_err(|_| allowed.clone())?;
    let h: u32 = h.trim().parse().map_err(|_| allowed.clone())?;
    let ok = |v: u32| (16..=8192).contains(&v) && v.is_multiple_of(2);
    if ok(w) && ok(h) { Ok((w, h)) } else { Err(allowed) }
}

/// Apply one `section.key=value` override to a parsed table. The value is read as a TOML value
/// (number, boolean, quoted string, array); anything else is taken as a bare string.
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), PresetError> {
    let (key, raw) = assignment.split_once('=').ok_or_else(|| {
        PresetError::Override(format!(
            "--set expects section.key=value, got `{assignment}` (no `=`)"
        ))
    })?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(|part| part.trim().is_empty()) {
        return Err(PresetError::Override(format!("--set has an empty key in `{assignment}`")));
    }
    let raw = raw.trim();
    let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(raw.into())),
        Err(_) => toml::Value::String(raw.into()),
    };
    let parts: Vec<&str> = key.split('.').map(str::trim).collect();
    let mut node = table;
    for part in &parts[..parts.len() - 1] {
        let entry =
            node.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        node = match entry {
            toml::Value::Table(t) => t,
            _ => {
                return Err(PresetError::Override(format!(
                    "--set {key}: `{part}` is a value, not a section"
                )));
            }
        };
    }
    node.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// How particles are coloured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ColourMode {
    /// By orientation θ mod π (cyclic map).
    #[default]
    Orientation,
    /// By number of contacts (discrete palette).
    Contacts,
    /// One neutral colour.
    None,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimal_preset_gets_defaults() {
        let p = Preset::from_toml("name = \"x\"", &[]).unwrap();
        assert_eq!(p.particles.count, 1000);
        assert_eq!(p.contact.stiffness, 3e4);
        assert_eq!(p.drive(), Drive::Oscillatory { strain_amplitude: 0.1, viscous_number: 0.1 });
    }

    #[test]
    fn the_paper_presets_settle_after_the_preshear_at_the_default_resettle_stiffness() {
        // The eight presets at k_n/P = 3×10⁴ that pre-shear name no resettle_stiffness: they
        // settle at 10³ and ramp back (docs/MODEL-NOTES.md, "The settling after the pre-shear").
        use crate::core::preparation::preshear_schedule;
        for name in ["fig1-frictional-presheared", "osc-g0-10-frictionless-presheared"] {
            let toml = crate::scene::builtin::builtin(name).unwrap();
            let p = Preset::from_toml(toml, &[]).unwrap();
            assert_eq!(p.preparation.resettle_stiffness, None, "{name}");
            let stages =
                preshear_schedule(&p.model_params(), 0.1, p.preshear_stop(), &p.schedule());
            let k: Vec<f64> = stages.iter().map(|s| s.stiffness).collect();
            assert_eq!(k, [3e4, 1e3, 1e4, 3e4], "{name}");
        }
    }

    #[test]
    fn overrides_set_values_and_strings() {
        let sets = vec![
            "particles.friction=0".to_string(),
            "drive.kind=steady".to_string(),
            "output.size=\"640x480\"".to_string(),
        ];
        let p = Preset::from_toml("name = \"x\"", &sets).unwrap();
        assert_eq!(p.particles.friction, 0.0);
        assert_eq!(p.drive.kind, DriveKind::Steady);
        assert_eq!(p.output.size.as_deref(), Some("640x480"));
    }

    #[test]
    fn out_of_range_values_name_key_value_and_range() {
        let err = Preset::from_toml("name = \"x\"\n[particles]\nfriction = -0.1", &[]).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("particles.friction") && msg.contains("-0.1") && msg.contains("μp ≥ 0"),
            "{msg}"
        );
        let err = Preset::from_toml("name = \"x\"", &["integrator.dt=0".into()]).unwrap_err();
        assert!(err.to_string().contains("integrator.dt"));
    }

    #[test]
    fn unknown_keys_and_types_are_parse_errors_with_position() {
        let err = Preset::from_toml("name = \"x\"\n[particles]\nfriciton = 0.1", &[]).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("friciton") && msg.contains("line 3"), "{msg}");
        let err =
            Preset::from_toml("name = \"x\"\n[particles]\ncount = \"many\"", &[]).unwrap_err();
        assert!(err.to_string().contains("line 3"), "{err}");
    }

    #[test]
    fn sizes_parse() {
        assert_eq!(parse_size("1280x720"), Ok((1280, 720)));
        assert!(parse_size("1281x720").is_err());
        assert!(parse_size("big").is_err());
    }
}
