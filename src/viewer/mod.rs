//! `arrest view [PRESET]`: the interactive viewer (eframe/egui on wgpu). With no preset it opens
//! the comparison of the paper's point: frictionless vs frictional (μp = 0.4) pre-sheared
//! ellipses under the same oscillatory shear, side by side (the sides can be made to differ in γ0
//! or the preparation instead).
//!
//! - [`protocol`]: commands, snapshots and the latest-wins slot between UI and workers;
//! - [`worker`]: the simulation thread (prepare, step, sample, publish); `history`: its
//!   observer of the sampler (plot history, relaxation fit, recording);
//! - `state`: what the user set and the simulations ([`ViewerState`]), apart from the window;
//! - `app`: the eframe app around it, applying every button as one `Action`;
//! - `panels`: controls and live plots; `canvas`: the scenes (shared renderer through a paint
//!   callback), pan, zoom and hover; `recorder`: screenshots and movies off the UI thread;
//!   `test_hook` (cargo feature `test-hook`, for tests only): the scripted window test
//!   (`ARREST_VIEW_TEST`).

mod app;
mod canvas;
mod history;
mod panels;
pub mod protocol;
mod recorder;
mod state;
#[cfg(feature = "test-hook")]
mod test_hook;
pub mod worker;

pub use state::{Differ, Scene, ViewerState};

use crate::scene::UsageError;
use anyhow::Result;
use std::path::PathBuf;

/// What to open.
#[derive(Clone, Debug, Default)]
pub struct ViewOptions {
    /// A built-in preset or a preset file (None: the comparison).
    pub preset: Option<String>,
    /// Cache of prepared states.
    pub cache: Option<PathBuf>,
    /// `KEY=VALUE` preset overrides, applied to every scene (both of a comparison).
    pub sets: Vec<String>,
}

/// Why there is no window, in one line, with what to use instead.
fn no_window(why: &str) -> anyhow::Error {
    anyhow::anyhow!(
        "cannot open the viewer: {why}; for results without a window use `arrest run` or `arrest demo`"
    )
}

/// Whether a display server is reachable (X11 or Wayland; other platforms have one).
fn has_display() -> bool {
    if cfg!(all(unix, not(target_os = "macos"))) {
        std::env::var_os("DISPLAY").is_some_and(|d| !d.is_empty())
            || std::env::var_os("WAYLAND_DISPLAY").is_some_and(|d| !d.is_empty())
    } else {
        true
    }
}

/// Open the viewer and run it until the window closes.
pub fn run(options: ViewOptions) -> Result<()> {
    let scene = match options.preset.as_deref() {
        None | Some("comparison") => Scene::Comparison,
        // A built-in name or a preset file; checked with the overrides just below.
        Some(name) => Scene::Single(name.to_string()),
    };
    // Bad presets and overrides are usage errors, reported before any window opens.
    let presets =
        ViewerState::presets_of(&scene, &options.sets).map_err(|e| UsageError(format!("{e:#}")))?;
    if !has_display() {
        return Err(no_window("no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"));
    }
    #[cfg(feature = "test-hook")]
    let test = test_hook::TestHook::from_env();
    #[cfg(not(feature = "test-hook"))]
    let test: Option<app::TestHook> = None;
    let mut wgpu_options = eframe::egui_wgpu::WgpuConfiguration::default();
    if std::env::var_os("ARREST_VIEW_NO_VSYNC").is_some() {
        // Frame-rate measurements: present as fast as frames are made.
        wgpu_options.surface.present_mode = wgpu::PresentMode::AutoNoVsync;
    }
    let native = eframe::NativeOptions {
        renderer: eframe::Renderer::Wgpu,
        wgpu_options,
        // Dithering costs a noise evaluation per pixel: measurable on software renderers.
        dithering: false,
        viewport: egui::ViewportBuilder::default()
            .with_title("arrest view")
            .with_inner_size([1280.0, 800.0])
            .with_min_inner_size([800.0, 560.0]),
        ..Default::default()
    };
    let cache = options.cache;
    let sets = options.sets;
    let result = eframe::run_native(
        "arrest view",
        native,
        Box::new(move |cc| {
            let app = app::ViewerApp::new(cc, scene, presets, cache, sets, test).map_err(
                |e| -> Box<dyn std::error::Error + Send + Sync> { format!("{e:#}").into() },
            )?;
            Ok(Box::new(app))
        }),
    );
    result.map_err(|e| {
        let text = e.to_string().replace('\n', " ");
        no_window(&format!("{text} (no usable display or GPU adapter?)"))
    })
}
