//! The viewer's panels: the controls (sliders, preset picker, preparation, speed, colouring,
//! pause / step / reset, screenshot and recordings), the live plots (S2, θ, φ, Z against
//! accumulated strain and the σ–γ Lissajous loop, with the fitted relaxation) and the hover
//! readout. Each `_ui` function draws and turns user input into commands; state lives in
//! [`ViewerState`].

use super::canvas::Hover;
use super::protocol::{Command, History, Snapshot, WorkerStatus};
use super::state::{COMPARISON, Differ, Scene, ViewerState};
use crate::render::ColourMode;
use crate::scene::builtin::BUILTIN;
use crate::scene::preset::PreparationKind;
use egui::{Color32, RichText};
use egui_plot::{Line, Plot, PlotPoints, Points};

/// The buttons the app carries out on the controls' (or the test script's) behalf: they need
/// UI-side resources (the recorder thread) or affect every simulation at once.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    /// "screenshot (PNG)": save a PNG of the scenes.
    Screenshot,
    /// "record MP4" / "stop MP4".
    ToggleMovie,
    /// "record to .rrd" / "stop .rrd" (a build without `rrd` has no such button).
    #[cfg_attr(not(feature = "rrd"), allow(dead_code))]
    ToggleRrd,
}

/// Per-cycle values are drawn as markers up to this many cycles, as a line beyond.
const MAX_CYCLE_MARKERS: usize = 60;
/// Closest spacing of plot grid lines, in points.
const PLOT_GRID_MIN_SPACING: f32 = 30.0;

/// Colours of the simulations in the plots (the first is the frictionless one in a comparison).
pub const SIM_COLOURS: [Color32; 2] =
    [Color32::from_rgb(31, 119, 180), Color32::from_rgb(214, 39, 40)];

fn friction_ui(ui: &mut egui::Ui, label: &str, mu: &mut f64) -> bool {
    let mut changed = false;
    ui.horizontal(|ui| {
        ui.label(label);
        let mut frictionless = *mu == 0.0;
        if ui.checkbox(&mut frictionless, "frictionless").changed() {
            *mu = if frictionless { 0.0 } else { 0.4 };
            changed = true;
        }
    });
    let r = ui.add(egui::Slider::new(mu, 0.0..=1.0).text("μp").step_by(0.01));
    // The slider's left end is an exact 0.
    if r.changed() {
        if *mu < 0.005 {
            *mu = 0.0;
        }
        changed = true;
    }
    changed
}

/// The controls; returns what the app has to do.
pub fn controls_ui(ui: &mut egui::Ui, state: &mut ViewerState, movie: bool) -> Vec<Action> {
    let mut actions = Vec::new();
    ui.heading("arrest view");
    ui.label(
        RichText::new("Orientational arrest of sheared ellipses: friction lets them forget.")
            .small(),
    );
    ui.separator();

    // Scene.
    let current = match &state.scene {
        Scene::Comparison => COMPARISON.to_string(),
        Scene::Single(n) => n.clone(),
    };
    let mut chosen = None;
    egui::ComboBox::from_label("scene").selected_text(&current).width(200.0).show_ui(ui, |ui| {
        if ui.selectable_label(state.scene == Scene::Comparison, COMPARISON).clicked() {
            chosen = Some(Scene::Comparison);
        }
        for (name, _) in BUILTIN {
            if ui.selectable_label(current == *name, *name).clicked() {
                chosen = Some(Scene::Single(name.to_string()));
            }
        }
    });
    if let Some(scene) = chosen
        && scene != state.scene
        && let Err(e) = state.load(scene)
    {
        state.say(format!("error: {e:#}"));
    }
    if let Some(note) =
        state.sims.first().and_then(|s| s.latest.as_ref()).and_then(|l| l.fidelity.clone())
    {
        ui.label(RichText::new(note).small().color(Color32::from_rgb(170, 90, 20)));
    }
    ui.separator();

    // What the sides of a comparison differ in.
    if state.comparing() {
        ui.horizontal(|ui| {
            ui.label("sides differ in:");
            let mut d = state.controls.differ;
            for choice in Differ::ALL {
                ui.radio_value(&mut d, choice, choice.name());
            }
            if d != state.controls.differ {
                state.set_differ(d);
            }
        });
        ui.separator();
    }
    // One control per side for the parameter the sides differ in, one for all otherwise.
    let sides = |state: &ViewerState, param: Differ| -> Vec<(usize, &'static str)> {
        if state.comparing() && state.controls.differ == param {
            vec![(0, "left:"), (1, "right:")]
        } else {
            vec![(0, "")]
        }
    };

    // Drive.
    ui.label(RichText::new("shear").strong());
    for (k, label) in sides(state, Differ::StrainAmplitude) {
        let mut g = state.controls.strain_amplitude[k];
        let slider = egui::Slider::new(&mut g, 1e-3..=10.0)
            .logarithmic(true)
            .text(format!("γ0 {label}").trim_end().to_string())
            .max_decimals(4);
        if ui.add(slider).changed() {
            state.set_strain_amplitude(k, g);
        }
    }
    let c = &mut state.controls;
    let j = ui.add(
        egui::Slider::new(&mut c.viscous_number, 1e-4..=1.0)
            .logarithmic(true)
            .text("J'")
            .max_decimals(5),
    );
    if j.changed() {
        let j = state.controls.viscous_number;
        state.broadcast(Command::SetViscousNumber(j));
    }
    ui.separator();
    ui.label(RichText::new("friction").strong());
    for (k, label) in sides(state, Differ::Friction) {
        let mut mu = state.controls.friction[k];
        if friction_ui(ui, label, &mut mu) {
            state.set_friction(k, mu);
        }
    }
    ui.separator();

    // Preparation and run control.
    ui.label(RichText::new("run").strong());
    for (k, label) in sides(state, Differ::Preparation) {
        ui.horizontal(|ui| {
            ui.label(format!("preparation {label}").trim_end().to_string() + ":");
            let mut prep = state.controls.preparation[k];
            ui.radio_value(&mut prep, PreparationKind::Random, "random");
            ui.radio_value(&mut prep, PreparationKind::Presheared, "pre-sheared");
            if prep != state.controls.preparation[k] {
                state.set_preparation(k, prep);
            }
        });
    }
    ui.horizontal(|ui| {
        let paused = state.controls.paused;
        if ui.button(if paused { "resume" } else { "pause" }).clicked() {
            state.controls.paused = !paused;
            state.broadcast(if paused { Command::Resume } else { Command::Pause });
        }
        if ui.button("step").clicked() {
            state.controls.paused = true;
            state.broadcast(Command::Step);
        }
        if ui.button("reset").clicked() {
            state.reset();
        }
    });
    ui.horizontal(|ui| {
        let mut fastest = state.controls.steps_per_frame.is_none();
        let mut changed = ui.checkbox(&mut fastest, "as fast as possible").changed();
        if !fastest {
            let mut n = state.controls.steps_per_frame.unwrap_or(20);
            changed |= ui
                .add(egui::DragValue::new(&mut n).range(1..=5000).suffix(" steps/frame"))
                .changed();
            state.controls.steps_per_frame = Some(n);
        } else {
            state.controls.steps_per_frame = None;
        }
        if changed {
            let s = state.speed();
            state.broadcast(Command::SetSpeed(s));
        }
    });
    ui.separator();

    // Drawing.
    ui.label(RichText::new("drawing").strong());
    ui.horizontal(|ui| {
        ui.label("colour:");
        let c = &mut state.controls.colour;
        ui.radio_value(c, ColourMode::Orientation, "orientation");
        ui.radio_value(c, ColourMode::Contacts, "contacts");
    });
    let mut forces = state.controls.forces;
    if ui.checkbox(&mut forces, "force network").changed() {
        state.controls.forces = forces;
        state.broadcast(Command::SetForces(forces));
    }
    ui.label(RichText::new("drag to pan, scroll to zoom, double-click to reset").small());
    ui.separator();

    // Outputs.
    ui.label(RichText::new("save").strong());
    ui.horizontal(|ui| {
        if ui.button("screenshot (PNG)").clicked() {
            actions.push(Action::Screenshot);
        }
        if ui.button(if movie { "stop MP4" } else { "record MP4" }).clicked() {
            actions.push(Action::ToggleMovie);
        }
    });
    #[cfg(feature = "rrd")]
    {
        let rec = state.sims.iter().any(|s| s.latest.as_ref().is_some_and(|l| l.recording_rrd));
        if ui.button(if rec { "stop .rrd" } else { "record to .rrd" }).clicked() {
            actions.push(Action::ToggleRrd);
        }
    }
    ui.separator();

    // Status.
    for sim in &state.sims {
        if let Some(l) = &sim.latest {
            status_ui(ui, &sim.label, l);
        } else {
            ui.label(format!("{}: starting…", sim.label));
        }
    }
    for m in &state.messages {
        ui.label(RichText::new(m).small());
    }
    actions
}

fn status_ui(ui: &mut egui::Ui, label: &str, s: &Snapshot) {
    let what = match &s.status {
        WorkerStatus::Preparing { label, fraction } => {
            format!("preparing… {label} {:.0} %", 100.0 * fraction)
        }
        WorkerStatus::Running => format!("running, {:.0} steps/s", s.steps_per_sec),
        WorkerStatus::Paused => "paused".into(),
        WorkerStatus::Failed(e) => format!("failed: {e}"),
    };
    ui.label(RichText::new(label).small().strong());
    ui.label(
        RichText::new(format!("{what}\nstep {}   γ_acc {:.3}", s.step, s.accumulated_strain))
            .small()
            .monospace(),
    );
    if let Some(r) = &s.relaxation {
        ui.label(
            RichText::new(format!(
                "S2 relaxes: κ⁻¹ = {:.1} ± {:.1}",
                r.kappa_inv, r.kappa_inv_stderr
            ))
            .small(),
        );
    }
}

/// A line of at most two points per column of a plot `columns` wide: beyond that, each column's
/// run of samples is drawn by its lowest and highest point (in sample order), which keeps the
/// envelope (peaks included) that striding would drop. Every point costs triangles, and on
/// software rasterizers triangles cost frame time.
fn thinned(x: &[f64], y: &[f64], columns: usize) -> PlotPoints<'static> {
    PlotPoints::new(envelope(x, y, columns))
}

/// The points of [`thinned`].
fn envelope(x: &[f64], y: &[f64], columns: usize) -> Vec<[f64; 2]> {
    let n = x.len().min(y.len());
    let columns = columns.max(1);
    if n <= 2 * columns {
        return (0..n).map(|k| [x[k], y[k]]).collect();
    }
    let run = n.div_ceil(columns);
    let mut pts = Vec::with_capacity(2 * columns + 1);
    for start in (0..n).step_by(run) {
        let end = (start + run).min(n);
        let (mut lo, mut hi) = (start, start);
        for k in start..end {
            if y[k] < y[lo] {
                lo = k;
            }
            if y[k] > y[hi] {
                hi = k;
            }
        }
        let (first, second) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        pts.push([x[first], y[first]]);
        if second != first {
            pts.push([x[second], y[second]]);
        }
    }
    if pts.last().is_some_and(|p| p[0] != x[n - 1] || p[1] != y[n - 1]) {
        pts.push([x[n - 1], y[n - 1]]);
    }
    pts
}

/// One plot: its id, title, and whether it shows the fitted relaxation.
struct PlotSpec<'a> {
    id: &'a str,
    title: &'a str,
    fit: bool,
}

fn series_plot(
    ui: &mut egui::Ui,
    spec: PlotSpec<'_>,
    width: f32,
    sims: &[(String, &Snapshot)],
    pick: impl Fn(&History) -> (&[f64], &[f64]),
    per_cycle: impl Fn(&History) -> Option<&[[f64; 2]]>,
) {
    let PlotSpec { id, title, fit } = spec;
    ui.vertical(|ui| {
        ui.label(RichText::new(title).small().strong());
        let plot = Plot::new(id)
            .show_background(false)
            // Only the coarser grid lines (at least 30 points apart; egui_plot's default starts at
            // 8): each line is shaded across the whole plot, and the fine ones cost about 1.5 ms
            // a frame on a software rasterizer for no legible gain in plots this small.
            .grid_spacing(egui::Rangef::new(PLOT_GRID_MIN_SPACING, 300.0))
            .width(width)
            .height((ui.available_height() - 6.0).max(120.0));
        // Physical pixel columns of the plot.
        let columns = (width * ui.ctx().pixels_per_point()).ceil() as usize;
        plot.allow_scroll(false).show(ui, |p| {
            for (k, (label, s)) in sims.iter().enumerate() {
                let colour = SIM_COLOURS[k % SIM_COLOURS.len()];
                let (x, y) = pick(&s.history);
                let line = thinned(x, y, columns);
                p.line(Line::new(label.clone(), line).color(colour.gamma_multiply(0.5)));
                if let Some(c) = per_cycle(&s.history)
                    && !c.is_empty()
                {
                    let name = format!("{label}, per cycle");
                    if c.len() <= MAX_CYCLE_MARKERS {
                        let points = PlotPoints::new(c.to_vec());
                        p.points(Points::new(name, points).color(colour).radius(2.5));
                    } else {
                        // Past that many, markers (tens of triangles each) become a line.
                        let (x, y): (Vec<f64>, Vec<f64>) = c.iter().map(|q| (q[0], q[1])).unzip();
                        let line = thinned(&x, &y, columns);
                        p.line(Line::new(name, line).color(colour).width(2.0));
                    }
                }
                if fit && let Some(r) = &s.relaxation {
                    let curve = r.curve(100);
                    p.line(
                        Line::new(
                            format!("{label}: fit κ⁻¹ = {:.1}", r.kappa_inv),
                            PlotPoints::new(curve),
                        )
                        .color(Color32::from_rgb(60, 60, 60))
                        .width(2.0),
                    );
                }
            }
        });
    });
}

/// The live plots, side by side.
pub fn plots_ui(ui: &mut egui::Ui, state: &ViewerState) {
    let sims: Vec<(String, &Snapshot)> = state
        .sims
        .iter()
        .filter_map(|s| s.latest.as_ref().map(|l| (short_label(&s.label), l)))
        .collect();
    if sims.is_empty() {
        ui.label("waiting for the first samples…");
        return;
    }
    // The key, one line above the plots instead of a legend inside one: the plots are a
    // fifth of the window wide, and a legend covered most of the S2 plot.
    ui.horizontal(|ui| {
        for (k, (label, s)) in sims.iter().enumerate() {
            let colour = SIM_COLOURS[k % SIM_COLOURS.len()];
            ui.label(RichText::new(label.as_str()).small().strong().color(colour));
            if let Some(r) = &s.relaxation {
                ui.label(RichText::new(format!("S2 fit κ⁻¹ = {:.1}", r.kappa_inv)).small());
            }
        }
        ui.label(
            RichText::new("faint line: samples · dots: per-cycle means · grey: fitted relaxation")
                .small()
                .weak(),
        );
    });
    let width = (ui.available_width() / 5.0 - 8.0).max(80.0);
    ui.horizontal(|ui| {
        series_plot(
            ui,
            PlotSpec { id: "plot-s2", title: "nematic order S2 vs γ_acc", fit: true },
            width,
            &sims,
            |h| (&h.accumulated_strain, &h.nematic_order),
            |h| Some(&h.cycle_nematic_order),
        );
        series_plot(
            ui,
            PlotSpec { id: "plot-theta", title: "mean angle θ(e·ŷ) (°) vs γ_acc", fit: false },
            width,
            &sims,
            |h| (&h.accumulated_strain, &h.mean_angle_deg),
            |h| Some(&h.cycle_mean_angle),
        );
        series_plot(
            ui,
            PlotSpec { id: "plot-phi", title: "packing fraction φ vs γ_acc", fit: false },
            width,
            &sims,
            |h| (&h.accumulated_strain, &h.packing_fraction),
            |_| None,
        );
        series_plot(
            ui,
            PlotSpec { id: "plot-z", title: "contact number Z vs γ_acc", fit: false },
            width,
            &sims,
            |h| (&h.accumulated_strain, &h.contact_number),
            |_| None,
        );
        series_plot(
            ui,
            PlotSpec {
                id: "plot-lissajous",
                title: "τ/P = −σxy/P vs γ (last 3 cycles)",
                fit: false,
            },
            width,
            &sims,
            |h| {
                let keep = 3 * h.samples_per_cycle.max(1) + 1;
                let from = h.len().saturating_sub(keep);
                (&h.strain[from..], &h.stress_ratio[from..])
            },
            |_| None,
        );
    });
}

fn short_label(label: &str) -> String {
    label.split(" (").next().unwrap_or(label).to_string()
}

/// The readout of the hovered particle, at the top-left of the canvas.
pub fn hover_ui(ui: &mut egui::Ui, h: &Hover) {
    let text = if h.wall {
        format!("wall particle {}", h.particle)
    } else {
        format!(
            "particle {}   θ = {:+.1}°   contacts = {}   max δn/(b_i+b_j) = {:.2e}",
            h.particle, h.angle_deg, h.contacts, h.max_overlap
        )
    };
    let rect = ui.max_rect();
    ui.painter().text(
        rect.left_bottom() + egui::vec2(8.0, -8.0),
        egui::Align2::LEFT_BOTTOM,
        text,
        egui::FontId::monospace(13.0),
        Color32::from_rgb(30, 30, 34),
    );
}

#[cfg(test)]
mod tests {
    use super::envelope;

    #[test]
    fn the_envelope_keeps_peaks_that_striding_drops() {
        // 10 000 samples of a slow wave with one-sample spikes at every 997th sample.
        let x: Vec<f64> = (0..10_000).map(|k| k as f64).collect();
        let y: Vec<f64> = x
            .iter()
            .map(|&t| if (t as usize) % 997 == 500 { 5.0 } else { (t / 800.0).sin() })
            .collect();
        let pts = envelope(&x, &y, 200);
        assert!(pts.len() <= 2 * 200 + 1, "{} points", pts.len());
        let spikes = pts.iter().filter(|p| p[1] == 5.0).count();
        assert_eq!(spikes, 10, "every spike is kept");
        assert!(pts.windows(2).all(|w| w[0][0] < w[1][0]), "in sample order");
        assert_eq!(*pts.last().unwrap(), [9999.0, y[9999]], "the newest sample is drawn");
        assert_eq!(pts[0], [0.0, 0.0]);
        // Short series are drawn whole.
        assert_eq!(envelope(&x[..300], &y[..300], 200).len(), 300);
    }
}
