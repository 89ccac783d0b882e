//! Pictures and recordings of a run: PNG frames, an MP4 movie, a Rerun recording, an
//! extended-XYZ trajectory for OVITO (`--dump`, written from the state itself in double
//! precision). Each is opened
//! only if asked for: no GPU device without frames or a movie, no recording stream without
//! `--rrd`, no contact network captured unless a colour mode or the force network needs it.
//!
//! Frames are taken at samples, one per `frame_every` of accumulated strain (default 0.1), or
//! `frames_per_cycle` times per oscillation period.

use crate::core::Evaluated;
use crate::driver::{CycleRecord, Observer, frame_info};
use crate::measure::cycle::CycleAverages;
use crate::measure::frame::{CaptureOptions, FrameSnapshot};
use crate::measure::instant::Sample;
use crate::render::colormap::OrientationMap;
use crate::render::{ColourMode, SceneStyle};
use crate::scene::preset::{DriveKind, Preset, parse_size};
use anyhow::{Context, Result, bail};
use std::path::PathBuf;

/// Default accumulated strain between frames.
pub const DEFAULT_FRAME_EVERY: f64 = 0.1;
/// Default movie frame rate.
pub const DEFAULT_FPS: u32 = 30;

/// What pictures and recordings to make.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OutputOptions {
    /// Directory of numbered PNG frames.
    pub png: Option<PathBuf>,
    /// MP4 movie.
    pub mp4: Option<PathBuf>,
    /// Rerun recording file.
    pub rrd: Option<PathBuf>,
    /// Address of a running Rerun viewer to stream to.
    pub rrd_connect: Option<String>,
    /// Extended-XYZ trajectory.
    pub dump: Option<PathBuf>,
    /// Accumulated strain between frames.
    pub frame_every: Option<f64>,
    /// Frames per oscillation period (instead of `frame_every`).
    pub frames_per_cycle: Option<u32>,
    /// Frame size.
    pub size: (u32, u32),
    /// Drawing style.
    pub style: SceneStyle,
    /// Movie frame rate.
    pub fps: u32,
}

impl OutputOptions {
    /// The preset's `[output]` section (flags given on the command line replace its keys).
    pub fn from_preset(preset: &Preset) -> Result<OutputOptions> {
        let o = &preset.output;
        let size = match &o.size {
            Some(s) => {
                parse_size(s).map_err(|allowed| anyhow::anyhow!("output.size {s}: {allowed}"))?
            }
            None => (1280, 720),
        };
        Ok(OutputOptions {
            png: o.png.clone(),
            mp4: o.mp4.clone(),
            rrd: o.rrd.clone(),
            rrd_connect: None,
            dump: o.dump.clone(),
            frame_every: o.frame_every,
            frames_per_cycle: o.frames_per_cycle,
            size,
            style: SceneStyle {
                colour: o.colour.unwrap_or_default(),
                forces: o.forces.unwrap_or(false),
            },
            fps: o.fps.unwrap_or(DEFAULT_FPS),
        })
    }

    /// Whether frames have to be rendered.
    pub fn wants_frames(&self) -> bool {
        self.png.is_some() || self.mp4.is_some()
    }

    /// Whether a recording is asked for.
    pub fn wants_rrd(&self) -> bool {
        self.rrd.is_some() || self.rrd_connect.is_some()
    }

    /// Whether anything at all is asked for.
    pub fn is_empty(&self) -> bool {
        !self.wants_frames() && !self.wants_rrd() && self.dump.is_none()
    }

    /// What a frame needs captured.
    pub fn capture(&self) -> CaptureOptions {
        CaptureOptions {
            contacts: self.style.colour == ColourMode::Contacts,
            forces: self.style.forces,
        }
    }

    /// Check, before the run starts, that what is asked for can be made (an encoder, a GPU
    /// adapter, support compiled in).
    pub fn check(&self) -> Result<()> {
        if self.wants_frames() && !cfg!(feature = "render") {
            bail!(
                "this build has no renderer (cargo feature `render`): --png and --mp4 are unavailable"
            );
        }
        if self.wants_rrd() && !cfg!(feature = "rrd") {
            bail!("this build has no Rerun support (cargo feature `rrd`): --rrd is unavailable");
        }
        #[cfg(feature = "render")]
        if self.mp4.is_some() {
            crate::io::mp4::check_encoder()?;
        }
        Ok(())
    }
}

/// When frames are taken, decided at each sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrameCadence {
    /// `frames` times per period of `samples` samples.
    PerCycle {
        /// Frames per period.
        frames: u64,
        /// Samples per period.
        samples: u64,
    },
    /// Every `every` of accumulated strain (the first sample at or after each mark).
    Strain {
        /// Spacing.
        every: f64,
        /// Next mark.
        next: f64,
    },
}

impl FrameCadence {
    /// The cadence of a preset with these options.
    pub fn new(preset: &Preset, options: &OutputOptions) -> FrameCadence {
        match (preset.drive.kind, options.frames_per_cycle) {
            (DriveKind::Oscillatory, Some(f)) => FrameCadence::PerCycle {
                frames: f as u64,
                samples: preset.measure.samples_per_cycle as u64,
            },
            _ => FrameCadence::Strain {
                every: options.frame_every.unwrap_or(DEFAULT_FRAME_EVERY),
                next: 0.0,
            },
        }
    }

    /// Whether sample `index` (at accumulated strain `strain`) is a frame.
    pub fn take(&mut self, index: u64, strain: f64) -> bool {
        match self {
            FrameCadence::PerCycle { frames, samples } => {
                index == 0 || (index * *frames) / *samples != ((index - 1) * *frames) / *samples
            }
            FrameCadence::Strain { every, next } => {
                if strain + 1e-12 >= *next {
                    while *next <= strain + 1e-12 {
                        *next += *every;
                    }
                    true
                } else {
                    false
                }
            }
        }
    }
}

/// Where frames go: the renderer and the files, opened on demand.
pub struct FrameSink {
    #[cfg(feature = "render")]
    renderer: Option<crate::render::Offscreen>,
    #[cfg(feature = "render")]
    png: Option<crate::io::png::PngSequence>,
    #[cfg(feature = "render")]
    mp4: Option<crate::io::mp4::Mp4Writer>,
    #[cfg(feature = "rrd")]
    rrd: Option<crate::io::rrd::RrdRecorder>,
    // Read by the renderer and the recording; a build with neither has no use for them.
    #[cfg_attr(not(any(feature = "render", feature = "rrd")), allow(dead_code))]
    style: SceneStyle,
    // The recording's particle colours (the renderer has its own map).
    #[cfg_attr(not(feature = "rrd"), allow(dead_code))]
    map: OrientationMap,
    frames: u64,
}

impl FrameSink {
    /// Open what `options` asks for (the GPU device first, so that a missing adapter fails
    /// before anything runs). `recording` names the Rerun recording.
    pub fn open(options: &OutputOptions, recording: &str) -> Result<FrameSink> {
        options.check()?;
        let _ = recording;
        #[cfg(feature = "render")]
        let (renderer, png, mp4) = if options.wants_frames() {
            let size = [options.size.0, options.size.1];
            let renderer = crate::render::Offscreen::new(size)?;
            let png =
                options.png.as_deref().map(crate::io::png::PngSequence::create).transpose()?;
            let mp4 = options
                .mp4
                .as_deref()
                .map(|p| crate::io::mp4::Mp4Writer::start(p, size, options.fps))
                .transpose()?;
            (Some(renderer), png, mp4)
        } else {
            (None, None, None)
        };
        #[cfg(feature = "rrd")]
        let rrd = match (&options.rrd, &options.rrd_connect) {
            (Some(path), _) => Some(crate::io::rrd::RrdRecorder::save(path, recording)?),
            (None, Some(addr)) => Some(crate::io::rrd::RrdRecorder::connect(addr, recording)?),
            (None, None) => None,
        };
        Ok(FrameSink {
            #[cfg(feature = "render")]
            renderer,
            #[cfg(feature = "render")]
            png,
            #[cfg(feature = "render")]
            mp4,
            #[cfg(feature = "rrd")]
            rrd,
            style: options.style,
            map: OrientationMap::new(),
            frames: 0,
        })
    }

    /// Frames rendered so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Log a sample's series (prefix "" for a single run, "name/" in the demo).
    pub fn log_sample(&self, prefix: &str, s: &Sample) -> Result<()> {
        #[cfg(feature = "rrd")]
        if let Some(r) = &self.rrd {
            r.log_sample(prefix, s)?;
        }
        let _ = (prefix, s);
        Ok(())
    }

    /// Log a cycle's averages.
    pub fn log_cycle(&self, prefix: &str, at: &Sample, c: &CycleAverages) -> Result<()> {
        #[cfg(feature = "rrd")]
        if let Some(r) = &self.rrd {
            r.log_cycle(prefix, at.step, at.time, at.accumulated_strain, c)?;
        }
        let _ = (prefix, at, c);
        Ok(())
    }

    /// Render `frames` side by side (their outlines go to the recording, under their prefixes).
    pub fn frame(&mut self, frames: &[(&str, &Sample, &FrameSnapshot)]) -> Result<()> {
        #[cfg(feature = "rrd")]
        if let Some(r) = &self.rrd {
            for (prefix, at, f) in frames {
                r.log_frame(prefix, at, f, |k| self.style.srgb_of(&f.particles[k], &self.map))?;
            }
        }
        #[cfg(feature = "render")]
        if let Some(renderer) = &mut self.renderer {
            let scenes: Vec<_> = frames.iter().map(|(_, _, f)| (*f, self.style)).collect();
            let size = renderer.size();
            let pixels = renderer.render(&scenes)?;
            if let Some(png) = &mut self.png {
                png.write(pixels, size)?;
            }
            if let Some(mp4) = &mut self.mp4 {
                mp4.write_frame(pixels)?;
            }
        }
        let _ = frames;
        self.frames += 1;
        Ok(())
    }

    /// Close the movie and the recording.
    pub fn finish(&mut self) -> Result<()> {
        #[cfg(feature = "render")]
        if let Some(mp4) = self.mp4.take() {
            mp4.finish()?;
        }
        #[cfg(feature = "rrd")]
        if let Some(r) = self.rrd.take() {
            r.finish()?;
        }
        Ok(())
    }
}

/// The observer of a single `arrest run`: frames at the cadence, series and cycles to the
/// recording.
pub struct RunOutputs {
    preset: Preset,
    label: String,
    cadence: FrameCadence,
    capture: CaptureOptions,
    sink: FrameSink,
    /// Whether frames are drawn or recorded (a dump alone captures no picture).
    pictures: bool,
    dump: Option<crate::io::xyz::XyzDump>,
}

impl RunOutputs {
    /// Open the outputs of a run of `preset`.
    pub fn open(preset: &Preset, options: &OutputOptions) -> Result<RunOutputs> {
        let label = format!("{} — μp = {}", preset.name, preset.particles.friction);
        let sink = FrameSink::open(options, &preset.name).context("opening the run's outputs")?;
        let dump = options.dump.as_deref().map(crate::io::xyz::XyzDump::create).transpose()?;
        Ok(RunOutputs {
            pictures: options.wants_frames() || options.wants_rrd(),
            dump,
            cadence: FrameCadence::new(preset, options),
            capture: options.capture(),
            preset: preset.clone(),
            label,
            sink,
        })
    }
}

impl Observer for RunOutputs {
    fn sample(&mut self, system: Evaluated<'_>, index: u64, s: &Sample) -> Result<()> {
        self.sink.log_sample("", s)?;
        if self.cadence.take(index, s.accumulated_strain) {
            if let Some(dump) = &mut self.dump {
                dump.write_frame(system)?;
            }
            if self.pictures {
                let info = frame_info(&self.preset, &self.label, &system, s);
                let frame = FrameSnapshot::capture(system, self.capture, info);
                self.sink.frame(&[("", s, &frame)])?;
            }
        }
        Ok(())
    }

    fn cycle(&mut self, r: &CycleRecord<'_>) -> Result<()> {
        self.sink.log_cycle("", r.at, &r.averages)
    }

    fn finish(&mut self) -> Result<()> {
        if let Some(dump) = self.dump.take() {
            dump.finish()?;
        }
        self.sink.finish()
    }
}
