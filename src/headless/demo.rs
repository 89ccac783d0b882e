//! `arrest demo`: the paper's point in one movie. Two pre-sheared packings, frictionless and
//! frictional (μp = 0.4), under the same oscillatory shear (γ0 = 0.1), side by side, coloured by
//! orientation: the frictional one forgets its pre-shear (S2 and θ relax), the frictionless one
//! stays arrested.
//!
//! The two runs are ordinary `arrest run`s of the built-in `demo` preset (μp overridden), each on
//! its own thread with its own data files (`DIR/frictional/`, `DIR/frictionless/`). They send
//! their samples and frames to this thread, which pairs the frames by index, renders them side
//! by side into `DIR/demo.mp4`, logs both to `DIR/demo.rrd` when built with the `rrd` feature
//! (under `frictional/` and `frictionless/`), and at the end plots S2 and θ against accumulated
//! strain into `DIR/demo.png`.

use super::outputs::{FrameCadence, FrameSink, OutputOptions};
use super::run::{self, RunRequest, RunStats};
use super::summary::{Table, per_cycle_means};
use crate::core::Evaluated;
use crate::driver::frame_info;
use crate::driver::{CycleRecord, Observer};
use crate::io::plot::{PALETTE, Panel, Series, plot_png};
use crate::measure::cycle::CycleAverages;
use crate::measure::frame::{CaptureOptions, FrameSnapshot};
use crate::measure::instant::Sample;
use crate::measure::relaxation::fit_relaxation;
use crate::render::{ColourMode, SceneStyle};
use crate::scene::Preset;
pub use crate::scene::demo::{SCENES, demo_presets};
use anyhow::{Context, Result, anyhow};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::mpsc;

/// Options of the demo.
#[derive(Clone, Debug)]
pub struct DemoOptions {
    /// Output directory.
    pub out: PathBuf,
    /// No progress bar.
    pub quiet: bool,
    /// Movie frame size.
    pub size: (u32, u32),
    /// Movie frame rate.
    pub fps: u32,
    /// Preparation cache.
    pub cache: Option<PathBuf>,
}

enum Msg {
    Sample(usize, Sample),
    Cycle(usize, Sample, CycleAverages),
    Frame(usize, Sample, FrameSnapshot),
    Done(usize, Result<RunStats>),
}

/// Forwards a run's samples and frames to the compositor.
struct Forward {
    scene: usize,
    preset: Preset,
    label: String,
    cadence: FrameCadence,
    capture: CaptureOptions,
    tx: mpsc::Sender<Msg>,
}

impl Observer for Forward {
    fn sample(&mut self, system: Evaluated<'_>, index: u64, s: &Sample) -> Result<()> {
        let send = |m| self.tx.send(m).map_err(|_| anyhow!("the demo's compositor stopped"));
        send(Msg::Sample(self.scene, *s))?;
        if self.cadence.take(index, s.accumulated_strain) {
            let info = frame_info(&self.preset, &self.label, &system, s);
            send(Msg::Frame(self.scene, *s, FrameSnapshot::capture(system, self.capture, info)))?;
        }
        Ok(())
    }

    fn cycle(&mut self, r: &CycleRecord<'_>) -> Result<()> {
        self.tx
            .send(Msg::Cycle(self.scene, *r.at, r.averages))
            .map_err(|_| anyhow!("the demo's compositor stopped"))
    }

    fn finish(&mut self) -> Result<()> {
        Ok(())
    }
}

/// Run the demo on its two scenes ([`demo_presets`]).
pub fn run_demo(opts: &DemoOptions, presets: [Preset; 2]) -> Result<()> {
    for (name, _, _) in SCENES {
        run::check_fresh(&opts.out.join(name))?;
    }
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("creating {}", opts.out.display()))?;
    let outputs = OutputOptions {
        mp4: Some(opts.out.join("demo.mp4")),
        rrd: cfg!(feature = "rrd").then(|| opts.out.join("demo.rrd")),
        size: opts.size,
        fps: opts.fps,
        style: SceneStyle { colour: ColourMode::Orientation, forces: false },
        ..OutputOptions::from_preset(&presets[0])?
    };
    // Encoder and GPU first: fail before any simulation if either is missing.
    let mut sink = FrameSink::open(&outputs, "arrest-demo")?;
    let cadence = FrameCadence::new(&presets[0], &outputs);
    let expected_frames = match cadence {
        FrameCadence::Strain { every, .. } => (presets[0].run.strain / every).floor() as u64 + 1,
        FrameCadence::PerCycle { frames, .. } => {
            (presets[0].run.strain / (4.0 * presets[0].drive.strain_amplitude)).round() as u64
                * frames
                + 1
        }
    };
    let mut bar = super::progress::Progress::new(
        opts.quiet,
        expected_frames,
        "demo",
        "{prefix:>8} [{bar:30}] {pos}/{len} frames {msg} ETA {eta}",
    );
    bar.set_message("preparing both packings…");
    let (tx, rx) = mpsc::channel();
    let results = std::thread::scope(|scope| -> Result<Vec<RunStats>> {
        for (k, preset) in presets.iter().enumerate() {
            let tx = tx.clone();
            let forward = Forward {
                scene: k,
                preset: preset.clone(),
                label: SCENES[k].1.to_string(),
                cadence,
                capture: outputs.capture(),
                tx: tx.clone(),
            };
            let req = RunRequest {
                preset: preset.clone(),
                out: opts.out.join(SCENES[k].0),
                threads: Some(1),
                quiet: true,
                cache: opts.cache.clone(),
            };
            scope.spawn(move || {
                let result = run::start(req, vec![Box::new(forward)]);
                let _ = tx.send(Msg::Done(k, result));
            });
        }
        drop(tx);
        let mut pending: [VecDeque<(Sample, FrameSnapshot)>; 2] =
            [VecDeque::new(), VecDeque::new()];
        let mut latest = [0.0f64; 2];
        let mut stats = vec![None, None];
        let mut failure = None;
        for msg in rx {
            match msg {
                Msg::Sample(k, s) => {
                    sink.log_sample(&format!("{}/", SCENES[k].0), &s)?;
                    latest[k] = s.accumulated_strain;
                }
                Msg::Cycle(k, at, c) => sink.log_cycle(&format!("{}/", SCENES[k].0), &at, &c)?,
                Msg::Frame(k, s, f) => {
                    pending[k].push_back((s, f));
                    while !pending[0].is_empty() && !pending[1].is_empty() {
                        let (s0, f0) = pending[0].pop_front().expect("non-empty");
                        let (s1, f1) = pending[1].pop_front().expect("non-empty");
                        sink.frame(&[("frictionless/", &s0, &f0), ("frictional/", &s1, &f1)])?;
                        bar.set_position(sink.frames());
                        bar.set_message(format!(
                            "γ_acc {:.2} / {:.2}",
                            latest[0].min(latest[1]),
                            presets[0].run.strain
                        ));
                    }
                }
                Msg::Done(k, r) => match r {
                    Ok(s) => stats[k] = Some(s),
                    Err(e) => failure = Some(e.context(format!("the {} run failed", SCENES[k].0))),
                },
            }
        }
        if let Some(e) = failure {
            return Err(e);
        }
        Ok(stats.into_iter().flatten().collect())
    })?;
    bar.complete();
    sink.finish()?;
    let tables = SCENES
        .iter()
        .map(|(name, _, _)| {
            let dir = opts.out.join(name);
            Ok((Table::read(&dir.join("timeseries.csv"))?, Table::read(&dir.join("cycles.csv"))?))
        })
        .collect::<Result<Vec<_>>>()?;
    plot_demo(opts, &presets, &tables)?;
    report(opts, &results, &tables);
    Ok(())
}

/// `demo.png`: S2 and θ_{e·ŷ} against accumulated strain for both scenes: every sample as a
/// thin pale line, the per-cycle values (S2 shear-rate weighted, θ the cycle mean) on top, and
/// the fitted relaxation where it resolves.
fn plot_demo(opts: &DemoOptions, presets: &[Preset], tables: &[(Table, Table)]) -> Result<()> {
    let panel = |title: &str, y: &str| Panel {
        title: title.into(),
        x_label: "accumulated strain γ_acc".into(),
        y_label: y.into(),
        ..Default::default()
    };
    let mut s2 = panel("nematic order S2", "S2");
    let mut theta = panel("mean angle θ(e·ŷ)", "θ (degrees)");
    let pale = |c: (u8, u8, u8)| {
        (
            ((c.0 as u16 + 2 * 255) / 3) as u8,
            ((c.1 as u16 + 2 * 255) / 3) as u8,
            ((c.2 as u16 + 2 * 255) / 3) as u8,
        )
    };
    for (k, ((name, label, _), (ts, cycles))) in SCENES.iter().zip(tables).enumerate() {
        let colour = PALETTE[k];
        let acc = ts.column("accumulated_strain");
        let cycle_acc = cycles.column("accumulated_strain");
        // θ per cycle: the mean of the cycle's samples.
        let th = ts.column("mean_angle_deg");
        let spc = presets[k].measure.samples_per_cycle as usize;
        let cycle_theta = per_cycle_means(&th, spc);
        for (panel, raw, per_cycle) in [
            (&mut s2, ts.column("nematic_order"), cycles.column("nematic_order")),
            (&mut theta, th.clone(), cycle_theta),
        ] {
            panel.series.push(Series {
                label: String::new(),
                x: acc.clone(),
                y: raw,
                colour: pale(colour),
                markers: false,
                ..Default::default()
            });
            panel.series.push(Series {
                label: format!("{label}, per cycle"),
                x: cycle_acc.clone(),
                y: per_cycle.clone(),
                colour,
                markers: true,
                ..Default::default()
            });
            // Block-bootstrap errors, as in summary.json (covariance errors are too small for
            // correlated cycles).
            let fit = fit_relaxation(&cycle_acc, &per_cycle, None);
            if fit.resolved {
                let (xs, ys) = fit.curve(100).into_iter().map(|[x, y]| (x, y)).unzip();
                panel.series.push(Series {
                    label: format!(
                        "fit ({name}): κ⁻¹ = {:.1} ± {:.1}",
                        fit.kappa_inv, fit.kappa_inv_stderr
                    ),
                    x: xs,
                    y: ys,
                    colour: PALETTE[6],
                    markers: false,
                    ..Default::default()
                });
            }
        }
    }
    plot_png(&opts.out.join("demo.png"), (1400, 560), &[s2, theta], (1, 2))
}

fn report(opts: &DemoOptions, stats: &[RunStats], tables: &[(Table, Table)]) {
    if opts.quiet {
        return;
    }
    for ((_, label, _), (ts, _)) in SCENES.iter().zip(tables) {
        let s2 = ts.column("nematic_order");
        let th = ts.column("mean_angle_deg");
        if let (Some(a), Some(b), Some(c), Some(d)) = (s2.first(), s2.last(), th.first(), th.last())
        {
            eprintln!("{label:>36}: S2 {a:.3} → {b:.3}, θ(e·ŷ) {c:+.1}° → {d:+.1}°");
        }
    }
    let steps: u64 = stats.iter().map(|s| s.steps).sum();
    let rrd = if cfg!(feature = "rrd") { ", demo.rrd" } else { "" };
    eprintln!("wrote {}/demo.mp4{rrd}, demo.png ({steps} steps in all)", opts.out.display());
}
