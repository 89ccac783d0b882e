//! A scripted run of the real window for tests (`ARREST_VIEW_TEST=<file.json>`): once every
//! simulation runs, it notes the step counts seen at two frames 20 frames apart, moves γ0 to
//! [`TEST_STRAIN_AMPLITUDE`] and counts the snapshots until the change shows, measures frame
//! times over [`MEASURED_FRAMES`] frames, takes a screenshot of the window (`<file>.png`), writes
//! the JSON report and closes the window. On the way it presses "screenshot (PNG)", "record to
//! .rrd" (the recording is closed when the window closes), after the timing "record MP4"
//! (stopped [`MOVIE_FRAMES`] frames later, and waited for), scrolls, drags and double-clicks on
//! the canvas through egui's input (noting zoom and pan after each), and notes the first hover
//! readout. Timing options: `ARREST_VIEW_TEST_FRAMES` (frames timed), `ARREST_VIEW_TEST_PAUSED`
//! (pause the simulations first), `ARREST_VIEW_TEST_MEASURE_AFTER` (seconds to wait first),
//! `ARREST_VIEW_TEST_KEEP_GAMMA0` (leave the scene's γ0; the report's `sides` then say what a
//! teacher sees: each side's accumulated strain and S2 at the start and at the measurement).
//! Not for users: nothing in the UI refers to it.

use super::canvas::{Hover, View};
use super::panels::Action;
use super::protocol::{Command, WorkerStatus};
use super::state::ViewerState;
use anyhow::{Context, Result};
use serde_json::{Value, json};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The γ0 the script sets.
pub const TEST_STRAIN_AMPLITUDE: f64 = 0.2;
/// Frames between the two step counts.
const STEP_FRAMES: u64 = 20;
/// Frames timed.
const MEASURED_FRAMES: usize = 180;
/// Where the scripted gestures start (window points: the window's centre, over the first scene
/// in both layouts, where Xvfb's pointer rests).
const GESTURE_AT: [f32; 2] = [640.0, 400.0];
/// Window frames between "record MP4" and "stop MP4".
const MOVIE_FRAMES: u64 = 60;
/// Longest wait for the movie to be written after "stop MP4".
const MOVIE_WAIT: Duration = Duration::from_secs(60);
/// The script gives up after this long.
const TIMEOUT: Duration = Duration::from_secs(900);

#[derive(Debug)]
enum Phase {
    WaitRunning,
    Steps {
        from_frame: u64,
        first: Vec<u64>,
    },
    Change {
        sent: Vec<u64>,
        snapshots: Vec<u64>,
        seen: Vec<Option<f64>>,
    },
    /// Let the run go on (its history grow) before timing (`ARREST_VIEW_TEST_MEASURE_AFTER`).
    Warm {
        until: Instant,
    },
    Measure {
        intervals: Vec<f64>,
        cpu: Vec<f64>,
        last: Instant,
    },
    /// Record a short movie ("record MP4", then "stop MP4" [`MOVIE_FRAMES`] frames later).
    Movie {
        frames: u64,
    },
    /// Scroll, drag and double-click on the canvas through egui's input (one step per frame).
    Gestures {
        step: u32,
    },
    /// Take a screenshot of the window, once the movie is written (or after [`MOVIE_WAIT`]).
    Screenshot {
        requested: bool,
        since: Instant,
    },
    Done,
}

/// The script's state.
pub struct TestHook {
    path: PathBuf,
    started: Instant,
    frame: u64,
    phase: Phase,
    report: serde_json::Map<String, serde_json::Value>,
    image: Arc<Mutex<Option<Arc<egui::ColorImage>>>>,
    /// Input events to give the next frame (the scripted gestures).
    events: Vec<egui::Event>,
    /// Frames timed (`ARREST_VIEW_TEST_FRAMES`, default [`MEASURED_FRAMES`]).
    measured_frames: usize,
    /// The γ0 the script sets ([`TEST_STRAIN_AMPLITUDE`], or the scene's own with
    /// `ARREST_VIEW_TEST_KEEP_GAMMA0`).
    gamma0: f64,
}

impl TestHook {
    /// The hook if `ARREST_VIEW_TEST` is set.
    pub fn from_env() -> Option<TestHook> {
        let path = std::env::var_os("ARREST_VIEW_TEST")?;
        Some(TestHook {
            path: PathBuf::from(path),
            started: Instant::now(),
            frame: 0,
            phase: Phase::WaitRunning,
            report: serde_json::Map::new(),
            image: Arc::new(Mutex::new(None)),
            events: Vec::new(),
            gamma0: TEST_STRAIN_AMPLITUDE,
            measured_frames: std::env::var("ARREST_VIEW_TEST_FRAMES")
                .ok()
                .and_then(|v| v.parse::<usize>().ok())
                .unwrap_or(MEASURED_FRAMES),
        })
    }

    fn steps(state: &ViewerState) -> Vec<u64> {
        state.sims.iter().map(|s| s.latest.as_ref().map_or(0, |l| l.step)).collect()
    }

    /// Called at the end of every frame with the particle under the pointer, if any; returns
    /// what the app should do for the script.
    pub fn frame(
        &mut self,
        ctx: &egui::Context,
        frame: &eframe::Frame,
        state: &mut ViewerState,
        hover: Option<&Hover>,
        view: &View,
    ) -> Vec<Action> {
        let mut requests = Vec::new();
        self.frame += 1;
        // The first hover readout (Xvfb's pointer rests at the screen centre, over the scenes).
        if let Some(h) = hover
            && !self.report.contains_key("hover")
        {
            self.report.insert(
                "hover".into(),
                json!({
                    "scene": h.scene,
                    "particle": h.particle,
                    "angle_deg": h.angle_deg,
                    "contacts": h.contacts,
                    "max_overlap": h.max_overlap,
                    "wall": h.wall,
                }),
            );
        }
        ctx.request_repaint();
        if self.started.elapsed() > TIMEOUT && !matches!(self.phase, Phase::Done) {
            self.report.insert("timeout".into(), json!(true));
            self.report.insert("phase".into(), json!(format!("{:?}", self.phase)));
            self.finish(ctx, state);
            return requests;
        }
        match &mut self.phase {
            Phase::WaitRunning => {
                let running = state.sims.iter().all(|s| {
                    s.latest.as_ref().is_some_and(|l| {
                        l.frame.is_some() && l.step > 0 && l.status == WorkerStatus::Running
                    })
                });
                if running {
                    self.report.insert(
                        "seconds_to_running".into(),
                        json!(self.started.elapsed().as_secs_f64()),
                    );
                    self.phase = Phase::Steps { from_frame: self.frame, first: Self::steps(state) };
                }
            }
            Phase::Steps { from_frame, first } => {
                if self.frame >= *from_frame + STEP_FRAMES {
                    self.report.insert("steps_first".into(), json!(first));
                    self.report.insert("steps_second".into(), json!(Self::steps(state)));
                    self.report.insert("frames_between".into(), json!(self.frame - *from_frame));
                    let sent = state.sims.iter().map(|s| s.received).collect();
                    // ARREST_VIEW_TEST_KEEP_GAMMA0: the scene's own γ0 (what a teacher sees),
                    // the slider is set to the value it already has.
                    let keep = std::env::var_os("ARREST_VIEW_TEST_KEEP_GAMMA0")
                        .is_some_and(|v| !v.is_empty());
                    let gamma0 = if keep {
                        state.sims[0]
                            .latest
                            .as_ref()
                            .and_then(|l| l.params.strain_amplitude)
                            .unwrap_or(TEST_STRAIN_AMPLITUDE)
                    } else {
                        TEST_STRAIN_AMPLITUDE
                    };
                    self.gamma0 = gamma0;
                    state.set_strain_amplitude(0, gamma0);
                    requests.push(Action::Screenshot);
                    requests.push(Action::ToggleRrd);
                    let n = state.sims.len();
                    self.phase = Phase::Change { sent, snapshots: vec![0; n], seen: vec![None; n] };
                }
            }
            Phase::Change { sent, snapshots, seen } => {
                for (k, sim) in state.sims.iter().enumerate() {
                    if seen[k].is_some() || sim.received <= sent[k] {
                        continue;
                    }
                    snapshots[k] = sim.received - sent[k];
                    let g = sim.latest.as_ref().and_then(|l| l.params.strain_amplitude);
                    if g.is_some_and(|g| (g - self.gamma0).abs() < 1e-12) {
                        seen[k] = g;
                    }
                }
                if seen.iter().all(Option::is_some) {
                    // ARREST_VIEW_TEST_PAUSED: time the frames with the simulations paused (what
                    // the UI alone costs).
                    if std::env::var_os("ARREST_VIEW_TEST_PAUSED").is_some_and(|v| !v.is_empty()) {
                        state.broadcast(Command::Pause);
                        self.report.insert("measured_paused".into(), json!(true));
                    }
                    self.report.insert("gamma0_requested".into(), json!(self.gamma0));
                    self.report.insert("gamma0_seen".into(), json!(seen));
                    self.report.insert("snapshots_until_seen".into(), json!(snapshots));
                    // ARREST_VIEW_TEST_MEASURE_AFTER=<seconds>: time the frames only after that
                    // long (a long history in the plots).
                    let after = std::env::var("ARREST_VIEW_TEST_MEASURE_AFTER")
                        .ok()
                        .and_then(|v| v.parse::<f64>().ok())
                        .filter(|s| s.is_finite() && *s > 0.0);
                    self.phase = match after {
                        Some(s) => {
                            Phase::Warm { until: Instant::now() + Duration::from_secs_f64(s) }
                        }
                        None => Phase::Measure {
                            intervals: Vec::new(),
                            cpu: Vec::new(),
                            last: Instant::now(),
                        },
                    };
                }
            }
            Phase::Warm { until } => {
                if Instant::now() >= *until {
                    self.phase = Phase::Measure {
                        intervals: Vec::new(),
                        cpu: Vec::new(),
                        last: Instant::now(),
                    };
                }
            }
            Phase::Measure { intervals, cpu, last } => {
                intervals.push(last.elapsed().as_secs_f64());
                *last = Instant::now();
                if let Some(c) = frame.info().cpu_usage {
                    cpu.push(c as f64);
                }
                if intervals.len() >= self.measured_frames {
                    let median = |v: &mut Vec<f64>| {
                        v.sort_by(f64::total_cmp);
                        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
                    };
                    let mean = intervals.iter().sum::<f64>() / intervals.len() as f64;
                    let mut iv = intervals.clone();
                    let mut cp = cpu.clone();
                    self.report.insert("fps_mean".into(), json!(1.0 / mean));
                    self.report.insert("frame_ms_median".into(), json!(1e3 * median(&mut iv)));
                    self.report.insert(
                        "frame_ms_max".into(),
                        json!(1e3 * iv.last().copied().unwrap_or(f64::NAN)),
                    );
                    let p90 = iv.get(iv.len() * 9 / 10).copied().unwrap_or(f64::NAN);
                    self.report.insert("frame_ms_p90".into(), json!(1e3 * p90));
                    let slow = iv.iter().filter(|&&t| t > 1.5 / 60.0).count();
                    self.report.insert("frames_over_25ms".into(), json!(slow));
                    let samples: Vec<usize> = state
                        .sims
                        .iter()
                        .map(|s| s.latest.as_ref().map_or(0, |l| l.history.len()))
                        .collect();
                    self.report.insert("history_samples".into(), json!(samples));
                    self.report.insert("cpu_ms_median".into(), json!(1e3 * median(&mut cp)));
                    self.report.insert("steps_after_measure".into(), json!(Self::steps(state)));
                    // What a teacher sees by now: each side's accumulated strain and its S2 at
                    // the start and at the end of the plotted history.
                    let sides: Vec<Value> = state
                        .sims
                        .iter()
                        .filter_map(|s| s.latest.as_ref())
                        .map(|l| {
                            let h = &l.history;
                            json!({
                                "friction": l.params.friction,
                                "accumulated_strain": l.accumulated_strain,
                                "steps_per_sec": l.steps_per_sec,
                                "s2_first": h.nematic_order.first(),
                                "s2_last": h.nematic_order.last(),
                                "strain_last": h.accumulated_strain.last(),
                            })
                        })
                        .collect();
                    self.report.insert("sides".into(), json!(sides));
                    self.report.insert(
                        "seconds_at_measure".into(),
                        json!(self.started.elapsed().as_secs_f64()),
                    );
                    // The movie after the timing: its off-screen frames share the cores.
                    requests.push(Action::ToggleMovie);
                    self.phase = Phase::Movie { frames: 0 };
                }
            }
            Phase::Movie { frames } => {
                *frames += 1;
                if *frames >= MOVIE_FRAMES {
                    requests.push(Action::ToggleMovie);
                    self.phase = Phase::Gestures { step: 0 };
                }
            }
            Phase::Gestures { step } => {
                let at = |x: f32| egui::pos2(GESTURE_AT[0] + x, GESTURE_AT[1]);
                let button = |x: f32, pressed: bool| egui::Event::PointerButton {
                    pos: at(x),
                    button: egui::PointerButton::Primary,
                    pressed,
                    modifiers: egui::Modifiers::NONE,
                };
                let e = &mut self.events;
                match *step {
                    0 => {
                        self.report.insert("zoom_before".into(), json!(view.zoom));
                        e.push(egui::Event::PointerMoved(at(0.0)));
                        e.push(egui::Event::MouseWheel {
                            unit: egui::MouseWheelUnit::Point,
                            delta: egui::vec2(0.0, 150.0),
                            phase: egui::TouchPhase::Move,
                            source: egui::MouseWheelSource::Unknown,
                            modifiers: egui::Modifiers::NONE,
                        });
                    }
                    // Smooth scrolling spreads the wheel over a few frames.
                    40 => {
                        self.report.insert("zoom_after_scroll".into(), json!(view.zoom));
                        self.report.insert("pan_before_drag".into(), json!(view.pan));
                        e.push(button(0.0, true));
                    }
                    41..=50 => e.push(egui::Event::PointerMoved(at(8.0 * (*step - 40) as f32))),
                    51 => e.push(button(80.0, false)),
                    53 => {
                        self.report.insert("pan_after_drag".into(), json!(view.pan));
                        e.push(egui::Event::PointerMoved(at(0.0)));
                    }
                    // A double click resets the view.
                    54 | 56 => e.push(button(0.0, true)),
                    55 | 57 => e.push(button(0.0, false)),
                    60 => {
                        self.report.insert("zoom_after_double_click".into(), json!(view.zoom));
                        self.report.insert("pan_after_double_click".into(), json!(view.pan));
                        self.phase = Phase::Screenshot { requested: false, since: Instant::now() };
                        return requests;
                    }
                    _ => {}
                }
                *step += 1;
            }
            Phase::Screenshot { requested, since } => {
                // The recorder reports the movie once ffmpeg has closed it.
                let movie_written = state.messages.iter().any(|m| m.contains(".mp4 ("));
                if !movie_written && since.elapsed() < MOVIE_WAIT {
                    return requests;
                }
                if !*requested {
                    let slot = Arc::clone(&self.image);
                    ctx.request_screenshot(move |img| {
                        *slot.lock().unwrap_or_else(|e| e.into_inner()) = Some(img);
                    });
                    *requested = true;
                    return requests;
                }
                let taken = self.image.lock().unwrap_or_else(|e| e.into_inner()).take();
                if let Some(img) = taken {
                    let png = self.path.with_extension("png");
                    let mut rgba = Vec::with_capacity(img.pixels.len() * 4);
                    for p in &img.pixels {
                        rgba.extend_from_slice(&p.to_srgba_unmultiplied());
                    }
                    let size = [img.size[0] as u32, img.size[1] as u32];
                    match crate::io::png::write_png(&png, &rgba, size) {
                        Ok(()) => {
                            self.report.insert("screenshot".into(), json!(png));
                            self.report.insert("screenshot_size".into(), json!(size));
                        }
                        Err(e) => {
                            self.report.insert("screenshot_error".into(), json!(format!("{e:#}")));
                        }
                    }
                    self.finish(ctx, state);
                }
            }
            Phase::Done => {}
        }
        requests
    }

    /// Give the frame about to start the scripted input events (from `App::raw_input_hook`).
    pub fn raw_input(&mut self, raw: &mut egui::RawInput) {
        raw.events.append(&mut self.events);
    }

    fn finish(&mut self, ctx: &egui::Context, state: &ViewerState) {
        let particles: Vec<usize> = state
            .sims
            .iter()
            .map(|s| {
                s.latest
                    .as_ref()
                    .and_then(|l| l.frame.as_ref())
                    .map_or(0, |f| f.particles.iter().filter(|p| !p.wall).count())
            })
            .collect();
        self.report.insert("particles".into(), json!(particles));
        self.report.insert("sims".into(), json!(state.sims.len()));
        self.report.insert("frames".into(), json!(self.frame));
        self.report.insert("messages".into(), json!(state.messages));
        if let Err(e) = self.write() {
            eprintln!("error: {e:#}");
        }
        self.phase = Phase::Done;
        ctx.send_viewport_cmd(egui::ViewportCommand::Close);
    }

    fn write(&self) -> Result<()> {
        let text = serde_json::to_string_pretty(&self.report)?;
        std::fs::write(&self.path, text).with_context(|| format!("writing {}", self.path.display()))
    }
}
