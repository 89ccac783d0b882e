//! Rerun recordings (`.rrd` files, or a stream to a running viewer).
//!
//! Timelines: `step` (a sequence), `accumulated_strain` and `time` (duration timelines whose
//! "seconds" are units of strain and of η_f/P). Entities:
//! - `series/<name>` scalars at every sample: `nematic_order`, `packing_fraction`,
//!   `contact_number`, `contact_number_nonrattler`, `mean_angle_deg`, `stress_ratio` (τ/P),
//!   `sigma_yy`, `wall_gap`, `shear_rate`, `strain`;
//! - `cycles/<name>` scalars once per oscillation period: `viscous_number`, `mu_abs`, `eta_abs`,
//!   `mu_prime`, `mu_double_prime`, `packing_fraction`, `contact_number`, `nematic_order`;
//! - `scene/particles` and `scene/walls`: ellipse outlines as line strips at frame times, in
//!   world units with y flipped (Rerun's 2D views point y down), coloured like the frames.

use crate::measure::cycle::CycleAverages;
use crate::measure::frame::FrameSnapshot;
use crate::measure::instant::Sample;
use anyhow::{Context, Result};
use rerun::{LineStrips2D, RecordingStream, RecordingStreamBuilder, Scalars};
use std::path::Path;

/// Points per ellipse outline.
const OUTLINE_POINTS: usize = 20;

/// Scalar series logged at every sample (entity name, value).
pub fn sample_series(s: &Sample) -> [(&'static str, f64); 10] {
    [
        ("nematic_order", s.nematic_order),
        ("packing_fraction", s.packing_fraction),
        ("contact_number", s.contact_number),
        ("contact_number_nonrattler", s.contact_number_nonrattler),
        ("mean_angle_deg", s.mean_angle_deg),
        ("stress_ratio", s.shear_stress / crate::core::units::PRESSURE),
        ("sigma_yy", s.stress.yy),
        ("wall_gap", s.wall_gap),
        ("shear_rate", s.shear_rate),
        ("strain", s.strain),
    ]
}

/// A recording being written (clones write to the same recording).
#[derive(Clone, Debug)]
pub struct RrdRecorder {
    rec: RecordingStream,
}

impl RrdRecorder {
    /// Record to a file (complete when [`RrdRecorder::finish`] returns).
    pub fn save(path: &Path, recording: &str) -> Result<RrdRecorder> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let rec = RecordingStreamBuilder::new("arrest")
            .recording_id(recording)
            .save(path)
            .with_context(|| format!("opening the Rerun recording {}", path.display()))?;
        Ok(RrdRecorder { rec })
    }

    /// Stream to a running Rerun viewer at `addr` (e.g. `rerun+http://127.0.0.1:9876/proxy`).
    pub fn connect(addr: &str, recording: &str) -> Result<RrdRecorder> {
        let rec = RecordingStreamBuilder::new("arrest")
            .recording_id(recording)
            .connect_grpc_opts(addr.to_string())
            .with_context(|| format!("connecting to the Rerun viewer at {addr}"))?;
        Ok(RrdRecorder { rec })
    }

    fn set_times(&self, step: u64, time: f64, accumulated_strain: f64) {
        self.rec.set_time_sequence("step", step as i64);
        self.rec.set_duration_secs("accumulated_strain", accumulated_strain.max(0.0));
        self.rec.set_duration_secs("time", time.max(0.0));
    }

    /// Log one sample's series, under `prefix` (e.g. "" or "frictional/").
    pub fn log_sample(&self, prefix: &str, s: &Sample) -> Result<()> {
        self.set_times(s.step, s.time, s.accumulated_strain);
        for (name, value) in sample_series(s) {
            if value.is_finite() {
                self.rec.log(format!("{prefix}series/{name}"), &Scalars::single(value))?;
            }
        }
        Ok(())
    }

    /// Log one cycle's averages (at the time of the cycle's last sample).
    pub fn log_cycle(
        &self,
        prefix: &str,
        step: u64,
        time: f64,
        accumulated_strain: f64,
        c: &CycleAverages,
    ) -> Result<()> {
        self.set_times(step, time, accumulated_strain);
        for (name, value) in [
            ("viscous_number", c.viscous_number),
            ("mu_abs", c.mu_abs),
            ("eta_abs", c.eta_abs),
            ("mu_prime", c.mu_prime),
            ("mu_double_prime", c.mu_double_prime),
            ("packing_fraction", c.packing_fraction),
            ("contact_number", c.contact_number),
            ("nematic_order", c.nematic_order),
        ] {
            if value.is_finite() {
                self.rec.log(format!("{prefix}cycles/{name}"), &Scalars::single(value))?;
            }
        }
        Ok(())
    }

    /// Log the ellipses of a frame (taken at sample `at`) as outlines; `colour(k)` gives
    /// particle k's sRGB colour.
    pub fn log_frame(
        &self,
        prefix: &str,
        at: &Sample,
        frame: &FrameSnapshot,
        colour: impl Fn(usize) -> [u8; 3],
    ) -> Result<()> {
        self.set_times(at.step, at.time, at.accumulated_strain);
        let mut strips = [Vec::new(), Vec::new()];
        let mut colours = [Vec::new(), Vec::new()];
        for (k, p) in frame.particles.iter().enumerate() {
            let outline: Vec<[f32; 2]> = (0..=OUTLINE_POINTS)
                .map(|m| {
                    let t = std::f32::consts::TAU * m as f32 / OUTLINE_POINTS as f32;
                    let (x, y) = (p.a * t.cos(), p.b * t.sin());
                    [p.x + p.dir[0] * x - p.dir[1] * y, -(p.y + p.dir[1] * x + p.dir[0] * y)]
                })
                .collect();
            let slot = p.wall as usize;
            strips[slot].push(outline);
            let [r, g, b] = colour(k);
            colours[slot].push(rerun::Color::from_rgb(r, g, b));
        }
        for (slot, name) in [(0, "particles"), (1, "walls")] {
            let strips = std::mem::take(&mut strips[slot]);
            let colours = std::mem::take(&mut colours[slot]);
            self.rec.log(
                format!("{prefix}scene/{name}"),
                &LineStrips2D::new(
                    strips.into_iter().map(rerun::components::LineStrip2D::from_iter),
                )
                .with_colors(colours)
                .with_radii([0.02f32]),
            )?;
        }
        Ok(())
    }

    /// Flush everything to the file or viewer.
    pub fn finish(self) -> Result<()> {
        self.rec.flush_blocking().context("flushing the Rerun recording")?;
        Ok(())
    }
}
