//! The viewer's eframe app: [`ViewerApp`] owns the UI-side resources (recorder thread, canvas
//! view, the test hook when built with it) around the [`ViewerState`](super::state::ViewerState)
//! and lays the window out: controls on the left, plots at the bottom, the scenes in the middle.
//! Every button — of the panels or of the test script — is one [`Action`] applied here.

use super::canvas::{self, CanvasScene, Hover, View};
use super::panels::{self, Action};
use super::protocol::next_free_path;
use super::recorder::Recorder;
use super::state::{Scene, ViewerState};
#[cfg(feature = "test-hook")]
use super::test_hook::TestHook;
use crate::render::colormap::{self, OrientationMap};
use crate::scene::Preset;
use anyhow::{Context, Result};
use std::path::PathBuf;
use std::time::Instant;

/// The scripted window test, when built with the `test-hook` feature (never in release builds
/// a user makes; `cargo test --features test-hook` runs it).
#[cfg(not(feature = "test-hook"))]
pub type TestHook = std::convert::Infallible;

/// The eframe app.
pub struct ViewerApp {
    /// State.
    pub state: ViewerState,
    recorder: Option<Recorder>,
    view: View,
    map: OrientationMap,
    hover: Option<Hover>,
    last_movie_frame: Instant,
    #[cfg_attr(not(feature = "test-hook"), allow(dead_code))]
    test: Option<TestHook>,
}

impl ViewerApp {
    /// The app, with its simulations started.
    pub fn new(
        cc: &eframe::CreationContext<'_>,
        scene: Scene,
        presets: Vec<(String, Preset)>,
        cache: Option<PathBuf>,
        sets: Vec<String>,
        test: Option<TestHook>,
    ) -> Result<ViewerApp> {
        let render_state = cc
            .wgpu_render_state
            .as_ref()
            .context("eframe started without the wgpu renderer (the viewer draws through wgpu)")?;
        canvas::install_renderer(render_state);
        // Light, like the frames and the legend (and projectors).
        cc.egui_ctx.set_visuals(egui::Visuals::light());
        let state = ViewerState::new(scene, presets, cache, sets, cc.egui_ctx.clone())?;
        let ctx = cc.egui_ctx.clone();
        let recorder = match Recorder::spawn(move || ctx.request_repaint()) {
            Ok(r) => Some(r),
            Err(e) => {
                eprintln!("warning: {e:#}; screenshots and movies are unavailable");
                None
            }
        };
        Ok(ViewerApp {
            state,
            recorder,
            view: View::default(),
            map: OrientationMap::new(),
            hover: None,
            last_movie_frame: Instant::now(),
            test,
        })
    }

    /// Screenshot of the scenes (off-screen, at the movie size).
    pub fn screenshot(&mut self) {
        match (self.state.frames(), &self.recorder) {
            (Some(frames), Some(r)) => {
                r.screenshot(next_free_path("screenshot", "png"), frames, self.state.style())
            }
            _ => self.state.say("no picture to save yet"),
        }
    }

    /// Start or stop the movie.
    pub fn toggle_movie(&mut self) {
        let Some(r) = &mut self.recorder else { return };
        if r.movie().is_some() {
            r.stop_movie();
        } else {
            r.start_movie(next_free_path("movie", "mp4"));
        }
    }

    /// Do what a button asks (of the panels or the test script).
    pub fn apply(&mut self, action: Action) {
        match action {
            Action::Screenshot => self.screenshot(),
            Action::ToggleMovie => self.toggle_movie(),
            #[cfg(feature = "rrd")]
            Action::ToggleRrd => self.state.toggle_rrd(),
            #[cfg(not(feature = "rrd"))]
            Action::ToggleRrd => self.state.say("this build has no Rerun support"),
        }
    }

    /// Whether a movie is being recorded.
    pub fn recording_movie(&self) -> bool {
        self.recorder.as_ref().is_some_and(|r| r.movie().is_some())
    }
}

impl eframe::App for ViewerApp {
    fn clear_color(&self, _visuals: &egui::Visuals) -> [f32; 4] {
        // The scene background, which the light theme's panel colour (#f8f8f8) all but equals:
        // panels and canvas are drawn without fills of their own.
        crate::render::overlay::to_color32(colormap::hex(colormap::BACKGROUND_SRGB))
            .to_normalized_gamma_f32()
    }

    fn raw_input_hook(&mut self, _ctx: &egui::Context, _raw_input: &mut egui::RawInput) {
        #[cfg(feature = "test-hook")]
        if let Some(test) = &mut self.test {
            test.raw_input(_raw_input);
        }
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let fresh = self.state.poll();
        if let Some(r) = &self.recorder {
            for m in r.messages() {
                self.state.say(m);
            }
        }
        if fresh
            && self.recording_movie()
            && self.last_movie_frame.elapsed().as_secs_f64() >= 1.0 / 30.0
            && let (Some(frames), Some(r)) = (self.state.frames(), &self.recorder)
        {
            r.movie_frame(frames, self.state.style());
            self.last_movie_frame = Instant::now();
        }

        let movie = self.recording_movie();
        // Panels without a fill: the window is cleared to the panel colour instead (see
        // `clear_color`), so no pixel is shaded twice just for a background — on a software
        // rasterizer the frame cost is proportional to the pixels shaded.
        let panel_frame = egui::Frame::side_top_panel(ui.style()).fill(egui::Color32::TRANSPARENT);
        let actions = egui::Panel::left("controls")
            .frame(panel_frame)
            .resizable(false)
            .exact_size(290.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical()
                    .show(ui, |ui| panels::controls_ui(ui, &mut self.state, movie))
                    .inner
            })
            .inner;
        for a in actions {
            self.apply(a);
        }
        egui::Panel::bottom("plots")
            .frame(panel_frame)
            .resizable(true)
            .min_size(160.0)
            .default_size(240.0)
            .show(ui, |ui| panels::plots_ui(ui, &self.state));
        egui::CentralPanel::no_frame().show(ui, |ui| {
            let style = self.state.style();
            let mut scenes = Vec::new();
            for sim in &self.state.sims {
                if let Some(l) = &sim.latest
                    && let Some(f) = &l.frame
                {
                    scenes.push(CanvasScene {
                        frame: f,
                        style,
                        max_overlap: &l.extras.max_overlap,
                    });
                }
            }
            if scenes.len() == self.state.sims.len() && !scenes.is_empty() {
                self.hover = canvas::canvas_ui(ui, &scenes, &mut self.view, &self.map);
            } else {
                self.hover = None;
                ui.centered_and_justified(|ui| {
                    let (label, fraction) =
                        self.state.preparing().unwrap_or_else(|| ("waiting".into(), 0.0));
                    ui.label(format!("preparing… {label} ({:.0} %)", 100.0 * fraction));
                });
            }
            if let Some(h) = &self.hover {
                panels::hover_ui(ui, h);
            }
        });
        #[cfg(feature = "test-hook")]
        {
            let actions = match &mut self.test {
                Some(test) => {
                    test.frame(ui.ctx(), frame, &mut self.state, self.hover.as_ref(), &self.view)
                }
                None => Vec::new(),
            };
            for a in actions {
                self.apply(a);
            }
        }
        #[cfg(not(feature = "test-hook"))]
        let _ = frame;
    }
}
