//! Rerun recordings (`.rrd` files, or a stream to a running viewer).
//!
//! Timelines: `step` (a sequence), `accumulated_strain` and `time` (duration timelines whose
//! "seconds" are units of strain and of η_f/P). Entities:
//! - `series/<name>` scalars at every sample: `nematic_order`, `packing_fraction`,
//!   `contact_number`, `contact_number_nonrattler`, `mean_angle_deg`, `stress_ratio` (τ/P),
//!   `sigma_yy`, `wall_gap`, `shear_rate`, `strain`;
//! - `cycles/<name>` scalars once per oscillation period: `viscous_number`, `mu_abs`, `eta_abs`,
//!   `mu_prime`, `mu_double_prime`, `packing_fraction`, `contact_number`, `nematic_order`;
//! - `scene/particles` and `scene/walls`: the ellipses at frame times as filled
//!   `Ellipsoids3D` in the plane z = 0 (semi-axes a, b and a thin z extent, rotated about z),
//!   one colour per particle, coloured like the frames; a 3D view looking down the z axis shows
//!   the frame. The semi-axes are logged with the first frame only (they never change: Rerun
//!   carries the latest value forward), later frames carry centres, rotations and colours.
//!
//! Series are buffered and sent as columns, one chunk per entity every [`FLUSH_ROWS`] samples
//! (and at [`RrdRecorder::finish`]): a chunk per sample costs several hundred bytes of
//! metadata each, which made two 200-particle demo runs' recordings ≈ 100 MB.

use crate::measure::cycle::CycleAverages;
use crate::measure::frame::FrameSnapshot;
use crate::measure::instant::Sample;
use anyhow::{Context, Result};
use rerun::{Ellipsoids3D, RecordingStream, RecordingStreamBuilder, Scalars, TimeColumn};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, Mutex};

/// Samples buffered per series before they are sent as one column chunk.
pub const FLUSH_ROWS: usize = 512;
/// Thickness (z half-extent) of the drawn ellipses, relative to their minor semi-axis.
const Z_HALF_EXTENT: f32 = 0.2;

/// One scalar series waiting to be sent: its rows on the three timelines.
#[derive(Debug, Default)]
struct Column {
    steps: Vec<i64>,
    strains: Vec<f64>,
    times: Vec<f64>,
    values: Vec<f64>,
}

/// The buffered series (by entity path) and which scenes have had their semi-axes logged.
#[derive(Debug, Default)]
struct Pending {
    columns: BTreeMap<String, Column>,
    shapes_logged: std::collections::BTreeSet<String>,
}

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

/// A recording being written (clones write to the same recording and share its buffers).
#[derive(Clone, Debug)]
pub struct RrdRecorder {
    rec: RecordingStream,
    pending: Arc<Mutex<Pending>>,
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
        Ok(RrdRecorder { rec, pending: Arc::default() })
    }

    /// Stream to a running Rerun viewer at `addr` (e.g. `rerun+http://127.0.0.1:9876/proxy`).
    pub fn connect(addr: &str, recording: &str) -> Result<RrdRecorder> {
        let rec = RecordingStreamBuilder::new("arrest")
            .recording_id(recording)
            .connect_grpc_opts(addr.to_string())
            .with_context(|| format!("connecting to the Rerun viewer at {addr}"))?;
        Ok(RrdRecorder { rec, pending: Arc::default() })
    }

    fn set_times(&self, step: u64, time: f64, accumulated_strain: f64) {
        self.rec.set_time_sequence("step", step as i64);
        self.rec.set_duration_secs("accumulated_strain", accumulated_strain.max(0.0));
        self.rec.set_duration_secs("time", time.max(0.0));
    }

    fn pending(&self) -> std::sync::MutexGuard<'_, Pending> {
        // A panic while holding the lock leaves plain buffers: still usable.
        self.pending.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Buffer one value of series `path` (skipped if not finite); send the column when full.
    fn push(&self, path: String, step: u64, time: f64, strain: f64, value: f64) -> Result<()> {
        if !value.is_finite() {
            return Ok(());
        }
        let full = {
            let mut p = self.pending();
            let c = p.columns.entry(path.clone()).or_default();
            c.steps.push(step as i64);
            c.strains.push(strain.max(0.0));
            c.times.push(time.max(0.0));
            c.values.push(value);
            (c.values.len() >= FLUSH_ROWS).then(|| std::mem::take(c))
        };
        match full {
            Some(c) => self.send(&path, c),
            None => Ok(()),
        }
    }

    /// Send one buffered series as a column chunk.
    fn send(&self, path: &str, c: Column) -> Result<()> {
        if c.values.is_empty() {
            return Ok(());
        }
        let timelines = [
            TimeColumn::new_sequence("step", c.steps),
            TimeColumn::new_duration_secs("accumulated_strain", c.strains),
            TimeColumn::new_duration_secs("time", c.times),
        ];
        let values = Scalars::new(c.values).columns_of_unit_batches()?;
        self.rec.send_columns(path, timelines, values)?;
        Ok(())
    }

    /// Send every buffered series.
    fn flush_columns(&self) -> Result<()> {
        let columns = std::mem::take(&mut self.pending().columns);
        for (path, c) in columns {
            self.send(&path, c)?;
        }
        Ok(())
    }

    /// Log one sample's series, under `prefix` (e.g. "" or "frictional/").
    pub fn log_sample(&self, prefix: &str, s: &Sample) -> Result<()> {
        for (name, value) in sample_series(s) {
            let path = format!("{prefix}series/{name}");
            self.push(path, s.step, s.time, s.accumulated_strain, value)?;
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
            self.push(format!("{prefix}cycles/{name}"), step, time, accumulated_strain, value)?;
        }
        Ok(())
    }

    /// Log the ellipses of a frame (taken at sample `at`) as filled ellipses in the plane z = 0;
    /// `colour(k)` gives particle k's sRGB colour.
    pub fn log_frame(
        &self,
        prefix: &str,
        at: &Sample,
        frame: &FrameSnapshot,
        colour: impl Fn(usize) -> [u8; 3],
    ) -> Result<()> {
        self.set_times(at.step, at.time, at.accumulated_strain);
        for (wall, name) in [(false, "particles"), (true, "walls")] {
            let path = format!("{prefix}scene/{name}");
            let mut centres = Vec::new();
            let mut rotations = Vec::new();
            let mut colours = Vec::new();
            let mut half_sizes = Vec::new();
            for (k, p) in frame.particles.iter().enumerate().filter(|(_, p)| p.wall == wall) {
                centres.push([p.x, p.y, 0.0]);
                // A rotation by θ about z: q = (0, 0, sin θ/2, cos θ/2), with θ from e.
                let half = 0.5 * p.dir[1].atan2(p.dir[0]);
                rotations.push(rerun::datatypes::Quaternion::from_xyzw([
                    0.0,
                    0.0,
                    half.sin(),
                    half.cos(),
                ]));
                let [r, g, b] = colour(k);
                colours.push(rerun::Color::from_rgb(r, g, b));
                half_sizes.push([p.a, p.b, Z_HALF_EXTENT * p.b]);
            }
            let first = self.pending().shapes_logged.insert(path.clone());
            if first && !wall {
                // z up, so a 3D view of `scene` looks down onto the plane of the ellipses; one
                // space per scene keeps the demo's two scenes apart.
                self.rec.log_static(
                    format!("{prefix}scene"),
                    &rerun::archetypes::ViewCoordinates::RIGHT_HAND_Z_UP(),
                )?;
            }
            let mut e = Ellipsoids3D::update_fields()
                .with_centers(centres)
                .with_quaternions(rotations)
                .with_colors(colours);
            if first {
                e = e
                    .with_half_sizes(half_sizes)
                    .with_fill_mode(rerun::components::FillMode::Solid);
            }
            self.rec.log(path, &e)?;
        }
        Ok(())
    }

    /// Flush everything to the file or viewer.
    pub fn finish(self) -> Result<()> {
        self.flush_columns()?;
        self.rec.flush_blocking().context("flushing the Rerun recording")?;
        Ok(())
    }
}

impl Drop for RrdRecorder {
    /// The last clone sends what is still buffered (a run that stopped on an error keeps its
    /// series up to the stop).
    fn drop(&mut self) {
        if Arc::strong_count(&self.pending) == 1 {
            let _ = self.flush_columns();
        }
    }
}
