//! The viewer's state, apart from the window: [`ViewerState`] holds what the user set (plain
//! values: the scene, the controls, which parameter the sides differ in) and the simulations
//! (worker handles and their newest snapshots). Everything here works without egui's window;
//! [`ViewerApp`](super::app::ViewerApp) draws it and owns the UI-side resources.

#[cfg(feature = "rrd")]
use super::protocol::next_free_path;
use super::protocol::{Command, Snapshot, Speed, WorkerStatus};
use super::worker::{WorkerConfig, WorkerHandle};
use crate::render::ColourMode;
use crate::render::SceneStyle;
use crate::scene::Preset;
use crate::scene::demo::{SCENES, TEACHING_SCENE, comparison_presets};
use crate::scene::preset::PreparationKind;
use anyhow::{Context, Result};
use std::path::PathBuf;
use std::sync::Arc;

/// The name of the comparison in the preset picker.
pub const COMPARISON: &str = "comparison (teach: μp = 0 vs 0.4)";

/// What the viewer shows.
#[derive(Clone, Debug, PartialEq)]
pub enum Scene {
    /// Two simulations side by side, differing in one parameter ([`Differ`]; μp by default).
    Comparison,
    /// One preset.
    Single(String),
}

/// What the two sides of a comparison differ in (each of the others is one control for both).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Differ {
    /// μp (the default: frictionless vs μp = 0.4).
    Friction,
    /// γ0 (by default 0.1 vs 1, both frictionless).
    StrainAmplitude,
    /// The preparation (random vs pre-sheared, both frictionless).
    Preparation,
}

impl Differ {
    /// Every choice, in the order the UI lists them.
    pub const ALL: [Differ; 3] = [Differ::Friction, Differ::StrainAmplitude, Differ::Preparation];

    /// Its name in the UI.
    pub fn name(self) -> &'static str {
        match self {
            Differ::Friction => "μp",
            Differ::StrainAmplitude => "γ0",
            Differ::Preparation => "preparation",
        }
    }
}

/// What the user set. Values are per simulation (the two sides of a comparison); a control
/// that is not the one the sides differ in sets every side.
#[derive(Clone, Debug, PartialEq)]
pub struct Controls {
    /// γ0 per simulation.
    pub strain_amplitude: Vec<f64>,
    /// μp per simulation.
    pub friction: Vec<f64>,
    /// J' (all simulations).
    pub viscous_number: f64,
    /// Preparation per simulation (used by reset).
    pub preparation: Vec<PreparationKind>,
    /// What the sides of a comparison differ in.
    pub differ: Differ,
    /// Steps per frame; None: as fast as possible.
    pub steps_per_frame: Option<u32>,
    /// Colouring.
    pub colour: ColourMode,
    /// Draw the force network.
    pub forces: bool,
    /// Paused.
    pub paused: bool,
}

/// One simulation: its worker and what it last published.
pub struct Sim {
    /// Label above the scene.
    pub label: String,
    /// The worker.
    pub worker: WorkerHandle,
    /// Newest snapshot.
    pub latest: Option<Snapshot>,
    /// Snapshots received.
    pub received: u64,
}

/// The application state, apart from the UI resources.
pub struct ViewerState {
    /// What is shown.
    pub scene: Scene,
    /// What the user set.
    pub controls: Controls,
    /// The simulations.
    pub sims: Vec<Sim>,
    /// Cache of prepared states.
    pub cache: Option<PathBuf>,
    /// `--set` overrides applied to every preset.
    pub sets: Vec<String>,
    /// Status messages (newest last).
    pub messages: Vec<String>,
    repaint: egui::Context,
}

impl ViewerState {
    /// Start the simulations of `scene`, whose presets ([`ViewerState::presets_of`]) are given.
    pub fn new(
        scene: Scene,
        presets: Vec<(String, Preset)>,
        cache: Option<PathBuf>,
        sets: Vec<String>,
        repaint: egui::Context,
    ) -> Result<Self> {
        let mut state = ViewerState {
            scene: scene.clone(),
            controls: Controls {
                strain_amplitude: vec![],
                friction: vec![],
                viscous_number: 0.1,
                preparation: vec![],
                differ: Differ::Friction,
                steps_per_frame: None,
                colour: ColourMode::Orientation,
                forces: false,
                paused: false,
            },
            sims: Vec::new(),
            cache,
            sets,
            messages: Vec::new(),
            repaint,
        };
        state.load_presets(scene, presets)?;
        Ok(state)
    }

    /// The presets of `scene`, with `sets` applied, and their labels.
    pub fn presets_of(scene: &Scene, sets: &[String]) -> Result<Vec<(String, Preset)>> {
        Ok(match scene {
            Scene::Comparison => {
                let presets = comparison_presets(TEACHING_SCENE, sets)?;
                SCENES
                    .iter()
                    .zip(presets)
                    .map(|((_, label, _), p)| (label.to_string(), p))
                    .collect()
            }
            Scene::Single(name) => {
                let p = crate::scene::resolve_preset(Some(name), sets)?;
                vec![(format!("{} — μp = {}", p.name, p.particles.friction), p)]
            }
        })
    }

    /// Replace the simulations by those of `scene`.
    pub fn load(&mut self, scene: Scene) -> Result<()> {
        let presets = Self::presets_of(&scene, &self.sets)?;
        self.load_presets(scene, presets)
    }

    /// Replace the simulations by those of `scene`, from its resolved presets (at least one).
    fn load_presets(&mut self, scene: Scene, presets: Vec<(String, Preset)>) -> Result<()> {
        let (_, first) = presets.first().context("a scene without presets")?;
        self.controls.viscous_number = first.drive.viscous_number;
        self.controls.strain_amplitude =
            presets.iter().map(|(_, p)| p.drive.strain_amplitude).collect();
        self.controls.preparation = presets
            .iter()
            .map(|(_, p)| match p.preparation.kind {
                PreparationKind::Random => PreparationKind::Random,
                _ => PreparationKind::Presheared,
            })
            .collect();
        self.controls.friction = presets.iter().map(|(_, p)| p.particles.friction).collect();
        self.controls.differ = Differ::Friction;
        let reuse = self.sims.len() == 1
            && presets.len() == 1
            && matches!(self.scene, Scene::Single(_))
            && matches!(scene, Scene::Single(_));
        if reuse {
            // One simulation to another: reuse the worker.
            for (sim, (label, p)) in self.sims.iter_mut().zip(presets) {
                sim.label = label;
                sim.latest = None;
                sim.worker.send(Command::LoadPreset(Box::new(p)));
            }
        } else {
            self.sims.clear();
            let threads = (std::thread::available_parallelism().map_or(1, |n| n.get())
                / presets.len())
            .max(1);
            for (label, preset) in presets {
                let ctx = self.repaint.clone();
                let config = WorkerConfig {
                    cache: self.cache.clone(),
                    threads,
                    paused: self.controls.paused,
                    speed: self.speed(),
                    ..WorkerConfig::new(preset, label.clone())
                };
                let worker = WorkerHandle::spawn(config, move || ctx.request_repaint())?;
                self.sims.push(Sim { label, worker, latest: None, received: 0 });
            }
        }
        self.scene = scene;
        if self.controls.forces {
            self.broadcast(Command::SetForces(true));
        }
        Ok(())
    }

    /// The speed the controls ask for.
    pub fn speed(&self) -> Speed {
        match self.controls.steps_per_frame {
            Some(n) => Speed::StepsPerFrame(n.max(1)),
            None => Speed::Fastest,
        }
    }

    /// Whether two simulations are shown side by side.
    pub fn comparing(&self) -> bool {
        self.sims.len() > 1
    }

    /// The sides a control for `param` sets: only side `k` if the comparison's sides differ in
    /// `param`, otherwise all of them.
    fn sides(&self, param: Differ, k: usize) -> std::ops::Range<usize> {
        if self.comparing() && self.controls.differ == param {
            k..(k + 1).min(self.sims.len())
        } else {
            0..self.sims.len()
        }
    }

    /// Set γ0 of side `k` (every side unless the sides differ in γ0).
    pub fn set_strain_amplitude(&mut self, k: usize, g: f64) {
        for i in self.sides(Differ::StrainAmplitude, k) {
            self.controls.strain_amplitude[i] = g;
            self.sims[i].worker.send(Command::SetStrainAmplitude(g));
        }
        self.relabel();
    }

    /// Set μp of side `k` (every side unless the sides differ in μp).
    pub fn set_friction(&mut self, k: usize, mu: f64) {
        for i in self.sides(Differ::Friction, k) {
            self.controls.friction[i] = mu;
            self.sims[i].worker.send(Command::SetFriction(mu));
        }
        self.relabel();
    }

    /// Restart side `k` (every side unless the sides differ in the preparation) from
    /// `preparation`.
    pub fn set_preparation(&mut self, k: usize, preparation: PreparationKind) {
        for i in self.sides(Differ::Preparation, k) {
            self.controls.preparation[i] = preparation;
            self.sims[i].worker.send(Command::Reset { preparation });
        }
        self.relabel();
    }

    /// Restart every side from its preparation.
    pub fn reset(&self) {
        for (sim, &preparation) in self.sims.iter().zip(&self.controls.preparation) {
            sim.worker.send(Command::Reset { preparation });
        }
    }

    /// Make the sides of the comparison differ in `differ` instead: the parameter they differed
    /// in becomes the left side's on both, the new one takes its default pair (μp 0 vs 0.4; γ0
    /// as now vs ten times that, at most 10; random vs pre-sheared), and both sides restart
    /// together.
    pub fn set_differ(&mut self, differ: Differ) {
        if !self.comparing() || differ == self.controls.differ {
            return;
        }
        let c = &mut self.controls;
        let n = self.sims.len();
        match c.differ {
            Differ::Friction => c.friction = vec![c.friction[0]; n],
            Differ::StrainAmplitude => c.strain_amplitude = vec![c.strain_amplitude[0]; n],
            Differ::Preparation => c.preparation = vec![c.preparation[0]; n],
        }
        match differ {
            Differ::Friction => c.friction = vec![0.0, 0.4],
            Differ::StrainAmplitude => {
                let g = c.strain_amplitude[0];
                c.strain_amplitude = vec![g, (10.0 * g).min(10.0)];
            }
            Differ::Preparation => {
                c.preparation = vec![PreparationKind::Random, PreparationKind::Presheared]
            }
        }
        c.differ = differ;
        for (k, sim) in self.sims.iter().enumerate() {
            let c = &self.controls;
            sim.worker.send(Command::SetFriction(c.friction[k]));
            sim.worker.send(Command::SetStrainAmplitude(c.strain_amplitude[k]));
            sim.worker.send(Command::Reset { preparation: c.preparation[k] });
        }
        self.relabel();
    }

    /// The label of side `k` of a comparison: what the sides differ in first.
    pub fn side_label(&self, k: usize) -> String {
        let c = &self.controls;
        let prep = |p: PreparationKind| match p {
            PreparationKind::Random => "random",
            _ => "pre-sheared",
        };
        let mu = c.friction[k];
        let friction = if mu == 0.0 {
            "frictionless, μp = 0".to_string()
        } else {
            format!("frictional, μp = {mu}")
        };
        match c.differ {
            Differ::Friction => format!("{friction} ({})", prep(c.preparation[k])),
            Differ::StrainAmplitude => {
                format!("γ0 = {}, {friction} ({})", c.strain_amplitude[k], prep(c.preparation[k]))
            }
            Differ::Preparation => format!("{} start, {friction}", prep(c.preparation[k])),
        }
    }

    /// Give every side of a comparison its current label.
    fn relabel(&mut self) {
        if !self.comparing() {
            return;
        }
        for k in 0..self.sims.len() {
            let label = self.side_label(k);
            if self.sims[k].label != label {
                self.sims[k].label = label.clone();
                self.sims[k].worker.send(Command::SetLabel(label));
            }
        }
    }

    /// The entity-path prefixes of the sides in a recording.
    #[cfg_attr(not(feature = "rrd"), allow(dead_code))]
    fn side_names(&self) -> Vec<String> {
        match (self.comparing(), self.controls.differ) {
            (false, _) => vec![String::new()],
            (true, Differ::Friction) => SCENES.iter().map(|(n, _, _)| format!("{n}/")).collect(),
            (true, _) => vec!["left/".into(), "right/".into()],
        }
    }

    /// Send a command to every simulation.
    pub fn broadcast(&self, command: Command) {
        for sim in &self.sims {
            sim.worker.send(command.clone());
        }
    }

    /// Take the workers' newest snapshots; true if any came.
    pub fn poll(&mut self) -> bool {
        let mut any = false;
        for sim in &mut self.sims {
            if let Some(s) = sim.worker.latest() {
                // Keep the last picture while a new packing is being prepared.
                let keep = s.frame.is_none() && sim.latest.is_some();
                let frame =
                    if keep { sim.latest.as_ref().and_then(|l| l.frame.clone()) } else { None };
                let mut s = s;
                if keep {
                    s.frame = frame;
                }
                sim.latest = Some(s);
                sim.received += 1;
                any = true;
            }
        }
        any
    }

    /// The drawing style the controls ask for.
    pub fn style(&self) -> SceneStyle {
        SceneStyle { colour: self.controls.colour, forces: self.controls.forces }
    }

    /// The frames of all simulations, if each has one.
    pub fn frames(&self) -> Option<Vec<Arc<crate::measure::frame::FrameSnapshot>>> {
        self.sims.iter().map(|s| s.latest.as_ref().and_then(|l| l.frame.clone())).collect()
    }

    /// Whether any simulation is preparing.
    pub fn preparing(&self) -> Option<(String, f64)> {
        self.sims.iter().find_map(|s| match s.latest.as_ref().map(|l| &l.status) {
            Some(WorkerStatus::Preparing { label, fraction }) => Some((label.clone(), *fraction)),
            None => Some(("starting".into(), 0.0)),
            _ => None,
        })
    }

    /// Add a status message.
    pub fn say(&mut self, m: impl Into<String>) {
        self.messages.push(m.into());
        if self.messages.len() > 6 {
            self.messages.remove(0);
        }
    }

    /// Start or stop the Rerun recording of all simulations.
    #[cfg(feature = "rrd")]
    pub fn toggle_rrd(&mut self) {
        let recording =
            self.sims.iter().any(|s| s.latest.as_ref().is_some_and(|l| l.recording_rrd));
        if recording {
            self.broadcast(Command::StopRrd);
            self.say("stopped the .rrd recording");
            return;
        }
        let path = next_free_path("recording", "rrd");
        match crate::io::rrd::RrdRecorder::save(&path, "arrest-view") {
            Ok(rec) => {
                let names = self.side_names();
                for (sim, prefix) in self.sims.iter().zip(names) {
                    sim.worker.send(Command::StartRrd { recorder: rec.clone(), prefix });
                }
                self.say(format!("recording to {}", path.display()));
            }
            Err(e) => self.say(format!("error: {e:#}")),
        }
    }
}
