//! A sweep spec: a base preset, the seeds, and the parameters varied — the product of the
//! `[grid]` lists times the rows of the `[zip]` lists (varied together) times the seeds.
//!
//! ```toml
//! name = "friction-amplitude"      # optional; default: the file's stem
//! description = "…"
//! base = "quick"                   # a built-in preset name or a path (relative to the spec)
//! seeds = [1, 2]                   # default [1]
//! threads = 1                      # threads per point (default 1)
//! [set]                            # overrides applied to every point
//! "run.strain" = 4.0
//! [grid]                           # the product of these lists
//! "particles.friction" = [0.0, 0.4]
//! [zip]                            # equal-length lists, varied together
//! "drive.strain_amplitude" = [0.1, 1.0]
//! "drive.viscous_number" = [0.1, 0.01]
//! [slurm]                          # resources of `--slurm` (all optional)
//! time = "02:00:00"                # per task; default: estimated from the throughput
//! partition = "…"
//! account = "…"
//! max_running = 8                  # the %M of --array
//! throughput = 2.5e6               # particle-steps/s per thread used for the estimate
//! ```
//!
//! Every point is resolved and validated before anything runs: a bad key or value names the
//! point and the key, and the sweep is refused (exit code 2).

use crate::core::params::{Derived, ModelParams};
use crate::core::preparation::{StopRule, preshear_schedule};
use crate::core::stability::stability;
use crate::scene::preset::PreparationKind;
use crate::scene::{Preset, UsageError, resolve_preset};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Particle-steps per second per thread assumed for wall-time estimates when the spec gives
/// none: about half of what the frictional α = 3 ellipses of `arrest bench` (N = 1000) ran at
/// on one thread of the project's 2-core AMD EPYC VM, 5.8–9.7×10⁶ (docs/BENCHMARKS.md, sessions
/// 32–33), for slower cluster cores and busy nodes.
pub const DEFAULT_THROUGHPUT: f64 = 4.0e6;

/// Steps allowed for a point's preparation in the estimate (compression, stiffening, settling;
/// 4–6×10⁵ were recorded for N = 300 at k_n/P = 10³, more at stiffer contacts).
pub const PREPARATION_STEPS: f64 = 1.0e6;

/// Strain a pre-shear that runs until steady is allowed in the estimate, in windows of its
/// no-drift test (12.9–13.9 were taken for the window of 10 in the scenes measured, N = 60–200).
pub const PRESHEAR_WINDOWS: f64 = 1.5;

/// Steps per particle allowed for the recompaction after a pre-shear at k_n/P = 10³, in
/// proportion to the stiffness it settles at (the recompaction is drag-limited: a time ∝ N,
/// steps ∝ k_n/P): 3.5–6.1×10⁶ steps were measured at N = 200 at 10³ (the demo's scene),
/// 9.08×10⁷ at N = 100 at 3×10⁴ (the paper's; docs/MODEL-NOTES.md, "The settling after the
/// pre-shear").
pub const RESETTLE_STEPS_PER_PARTICLE: f64 = 3.0e4;

/// Steps per particle allowed for the ramp from a softer settling back to the target
/// stiffness: 9.2×10⁶ were measured at N = 100 from 10³ to 3×10⁴ (the stiffened contacts open
/// the column again).
pub const RAMP_STEPS_PER_PARTICLE: f64 = 1.0e5;

/// Slurm resources of a sweep (`[slurm]`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmSpec {
    /// Wall-time limit per task (`--time`, e.g. "02:00:00"); None: estimated.
    pub time: Option<String>,
    /// Slurm partition.
    pub partition: Option<String>,
    /// Slurm account.
    pub account: Option<String>,
    /// Most array tasks running at once (`--array=…%M`).
    pub max_running: Option<u32>,
    /// Particle-steps per second per thread for the wall-time estimate.
    pub throughput: Option<f64>,
}

/// A sweep spec as written (see the module doc).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Name (default: the spec file's stem).
    #[serde(default)]
    pub name: String,
    /// What the sweep is for.
    #[serde(default)]
    pub description: String,
    /// The base preset: a built-in name or a path.
    pub base: String,
    /// Seeds; every combination runs once per seed.
    #[serde(default = "default_seeds")]
    pub seeds: Vec<u64>,
    /// Threads per point.
    #[serde(default = "default_threads")]
    pub threads: usize,
    /// Overrides applied to every point, `"section.key" = value`.
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
    /// Lists whose product is swept.
    #[serde(default)]
    pub grid: BTreeMap<String, Vec<toml::Value>>,
    /// Equal-length lists varied together.
    #[serde(default)]
    pub zip: BTreeMap<String, Vec<toml::Value>>,
    /// Slurm resources.
    #[serde(default)]
    pub slurm: SlurmSpec,
}

fn default_seeds() -> Vec<u64> {
    vec![1]
}

fn default_threads() -> usize {
    1
}

/// One point of a sweep: its overrides of the base preset and where it runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Position in the sweep (the Slurm array index).
    pub index: usize,
    /// Directory name under `points/`, made of the varied values and the seed.
    pub name: String,
    /// The varied keys and their values (as TOML text), in column order.
    pub params: Vec<(String, String)>,
    /// The seed.
    pub seed: u64,
    /// Every override of the base preset, in order (spec `[set]`, command-line `--set`, the
    /// varied values, the seed).
    pub sets: Vec<String>,
    /// Accumulated strain the point runs (for progress and estimates).
    pub strain: f64,
    /// Estimated steps (preparation allowance included) and mobile particles.
    pub estimated_particle_steps: f64,
}

impl SweepSpec {
    /// Parse a spec; `default_name` is used when it has no `name`.
    pub fn parse(text: &str, default_name: &str) -> Result<SweepSpec, UsageError> {
        let mut spec: SweepSpec =
            toml::from_str(text).map_err(|e| UsageError(format!("sweep spec: {e}")))?;
        if spec.name.is_empty() {
            spec.name = default_name.to_string();
        }
        spec.validate_shape()?;
        Ok(spec)
    }

    /// Read a spec file, or a built-in sweep by name.
    pub fn load(name_or_path: &str) -> Result<(SweepSpec, Option<std::path::PathBuf>), UsageError> {
        if let Some(text) = builtin_sweep(name_or_path) {
            return Ok((SweepSpec::parse(text, name_or_path)?, None));
        }
        let path = Path::new(name_or_path);
        let text = std::fs::read_to_string(path).map_err(|e| {
            UsageError(format!(
                "no built-in sweep or readable file named `{name_or_path}` ({e}); `arrest presets` lists the built-in sweeps"
            ))
        })?;
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("sweep");
        let spec = SweepSpec::parse(&text, stem)
            .map_err(|e| UsageError(format!("{}: {}", path.display(), e.0)))?;
        Ok((spec, path.parent().map(Path::to_path_buf)))
    }

    fn validate_shape(&self) -> Result<(), UsageError> {
        if self.seeds.is_empty() {
            return Err(UsageError("sweep spec: seeds must list at least one seed".into()));
        }
        if self.threads == 0 {
            return Err(UsageError("sweep spec: threads must be ≥ 1".into()));
        }
        let mut seen = std::collections::BTreeSet::new();
        for (key, values) in self.grid.iter().chain(&self.zip) {
            if values.is_empty() {
                return Err(UsageError(format!("sweep spec: `{key}` lists no values")));
            }
            if !seen.insert(key) {
                return Err(UsageError(format!("sweep spec: `{key}` is in both [grid] and [zip]")));
            }
            if key == "seed" {
                return Err(UsageError("sweep spec: vary the seed with `seeds = […]`".into()));
            }
        }
        for key in self.grid.keys().chain(self.zip.keys()).chain(self.set.keys()) {
            if key.starts_with("output.") {
                return Err(UsageError(format!(
                    "sweep spec: `{key}`: sweeps write data only (run a point with `arrest run` for pictures)"
                )));
            }
        }
        let lengths: Vec<usize> = self.zip.values().map(Vec::len).collect();
        if lengths.windows(2).any(|w| w[0] != w[1]) {
            let list: Vec<String> =
                self.zip.iter().map(|(k, v)| format!("{k}: {}", v.len())).collect();
            return Err(UsageError(format!(
                "sweep spec: the [zip] lists must have equal lengths ({})",
                list.join(", ")
            )));
        }
        if let Some(t) = &self.slurm.time {
            parse_slurm_time(t).ok_or_else(|| {
                UsageError(format!(
                    "sweep spec: slurm.time = {t:?}: expected [D-]HH:MM:SS or MM:SS or minutes"
                ))
            })?;
        }
        if let Some(t) = self.slurm.throughput
            && !(t > 0.0 && t.is_finite())
        {
            return Err(UsageError(format!("sweep spec: slurm.throughput = {t}: must be > 0")));
        }
        Ok(())
    }

    /// The base preset reference, resolved against the spec's folder when it names a file there.
    pub fn base_ref(&self, spec_dir: Option<&Path>) -> String {
        if let Some(dir) = spec_dir {
            let candidate = dir.join(&self.base);
            if crate::scene::builtin::builtin(&self.base).is_none() && candidate.exists() {
                return candidate.display().to_string();
            }
        }
        self.base.clone()
    }

    /// Every point, resolved and validated, with `extra_sets` (`--set`) applied after the
    /// spec's `[set]`.
    pub fn points(
        &self,
        base: &str,
        extra_sets: &[String],
    ) -> Result<Vec<(Point, Preset)>, UsageError> {
        let mut combos: Vec<Vec<(String, toml::Value)>> = vec![Vec::new()];
        for (key, values) in &self.grid {
            combos = combos
                .into_iter()
                .flat_map(|c| {
                    values.iter().map(move |v| {
                        let mut c = c.clone();
                        c.push((key.clone(), v.clone()));
                        c
                    })
                })
                .collect();
        }
        let rows = self.zip.values().next().map_or(1, Vec::len);
        let mut with_zip = Vec::new();
        for c in &combos {
            for r in 0..rows {
                let mut c = c.clone();
                for (key, values) in &self.zip {
                    c.push((key.clone(), values[r].clone()));
                }
                with_zip.push(c);
            }
        }
        let mut fixed: Vec<String> = self.set.iter().map(|(k, v)| format!("{k}={v}")).collect();
        fixed.extend(extra_sets.iter().cloned());
        let short = short_names(self.grid.keys().chain(self.zip.keys()));
        let mut points = Vec::new();
        for combo in &with_zip {
            for &seed in &self.seeds {
                let index = points.len();
                let mut sets = fixed.clone();
                let mut params = Vec::new();
                let mut name_parts = Vec::new();
                for (key, value) in combo {
                    let text = value.to_string();
                    sets.push(format!("{key}={text}"));
                    let bare = value.as_str().map_or_else(|| text.clone(), str::to_string);
                    name_parts.push(format!("{}={}", short[key], file_safe(&bare)));
                    params.push((key.clone(), text));
                }
                sets.push(format!("seed={seed}"));
                name_parts.push(format!("seed={seed}"));
                let preset = resolve_preset(Some(base), &sets).map_err(|e| {
                    let what: Vec<String> =
                        params.iter().map(|(k, v)| format!("{k} = {v}")).collect();
                    UsageError(format!(
                        "sweep point {index} ({}{}seed {seed}): {}",
                        what.join(", "),
                        if what.is_empty() { "" } else { ", " },
                        e.0
                    ))
                })?;
                let s = stability(&preset.model_params());
                if s.margin < 1.0 {
                    return Err(UsageError(format!(
                        "sweep point {index}: integrator.dt = {} t0 is beyond the stability limit (largest stable {:.4})",
                        preset.integrator.dt, s.max_dt_over_t0
                    )));
                }
                let strain = preset.run.strain;
                let estimated_particle_steps = (estimated_steps(&preset)
                    + estimated_preparation_steps(&preset))
                    * preset.particles.count as f64;
                let name = name_parts.join("_");
                points.push((
                    Point { index, name, params, seed, sets, strain, estimated_particle_steps },
                    preset,
                ));
            }
        }
        Ok(points)
    }
}

/// Steps of a preset's run (after preparation): the drive's time to accumulate the run's
/// strain over the time step (the run's time for drive "none").
pub fn estimated_steps(preset: &Preset) -> f64 {
    let dt = Derived::new(&preset.model_params()).dt;
    let time = preset.drive().time_to_accumulate(preset.run.strain).unwrap_or(preset.run.time);
    time / dt
}

/// Steps of a preset's preparation in the estimate: [`PREPARATION_STEPS`] to compress and
/// settle, and for a pre-sheared packing its pre-shear (the fixed strain, or
/// [`PRESHEAR_WINDOWS`] windows of the steady rule, at J and the pre-shear's stiffness) and the
/// settling after it ([`RESETTLE_STEPS_PER_PARTICLE`] × N × (k/10³) at the stiffness k it
/// settles at, and [`RAMP_STEPS_PER_PARTICLE`] × N for a ramp back to a stiffer target). A
/// pre-sheared point at the paper's settings (N = 1000, k_n/P = 3×10⁴, settling at 10³) is
/// allowed ≈ 1.5×10⁸ steps of preparation, as many as its run.
pub fn estimated_preparation_steps(preset: &Preset) -> f64 {
    if preset.preparation.kind != PreparationKind::Presheared {
        return PREPARATION_STEPS;
    }
    // The stages the preparation runs (their stiffnesses and steps follow the preset's options
    // exactly as in `prepare_presheared`): the pre-shear, the settling after it, any ramp.
    let target = preset.model_params();
    let q = &preset.preparation;
    let stages = preshear_schedule(
        &target,
        q.presheared_viscous_number,
        preset.preshear_stop(),
        &preset.schedule(),
    );
    let (shear, settle) = (&stages[0], &stages[1]);
    let strain = match shear.stop {
        StopRule::Strain { strain } => strain,
        StopRule::SteadyOrientation { window, .. } => PRESHEAR_WINDOWS * window,
        StopRule::Settled { .. } => 0.0,
    };
    let dt = Derived::new(&ModelParams { stiffness: shear.stiffness, ..target.clone() }).dt;
    let preshear = shear.drive.time_to_accumulate(strain).map_or(0.0, |t| t / dt);
    let n = preset.particles.count as f64;
    let mut settling = RESETTLE_STEPS_PER_PARTICLE * n * settle.stiffness / 1e3;
    if settle.stiffness < target.stiffness {
        settling += RAMP_STEPS_PER_PARTICLE * n;
    }
    PREPARATION_STEPS + preshear + settling
}

/// The last segment of each key, or the whole key (dots as `-`) where two keys share it.
fn short_names<'a>(keys: impl Iterator<Item = &'a String>) -> BTreeMap<String, String> {
    let keys: Vec<&String> = keys.collect();
    let last = |k: &str| k.rsplit('.').next().unwrap_or(k).to_string();
    keys.iter()
        .map(|k| {
            let l = last(k);
            let clash = keys.iter().filter(|o| last(o) == l).count() > 1;
            ((*k).clone(), if clash { k.replace('.', "-") } else { l })
        })
        .collect()
}

/// A value as it may appear in a directory name.
fn file_safe(text: &str) -> String {
    text.chars()
        .map(|c| if c.is_ascii_alphanumeric() || "-+.".contains(c) { c } else { '-' })
        .collect()
}

/// Seconds of a Slurm time limit: `[D-]HH:MM:SS`, `MM:SS`, or minutes.
pub fn parse_slurm_time(text: &str) -> Option<u64> {
    let (days, rest) = match text.split_once('-') {
        Some((d, r)) => (d.parse::<u64>().ok()?, r),
        None => (0, text),
    };
    let parts: Vec<u64> = rest.split(':').map(|p| p.parse().ok()).collect::<Option<_>>()?;
    let secs = match parts.as_slice() {
        [m] => m * 60,
        [m, s] => m * 60 + s,
        [h, m, s] => h * 3600 + m * 60 + s,
        _ => return None,
    };
    Some(days * 86_400 + secs)
}

/// Seconds as a Slurm time limit `D-HH:MM:SS`.
pub fn format_slurm_time(secs: u64) -> String {
    let (d, r) = (secs / 86_400, secs % 86_400);
    format!("{d}-{:02}:{:02}:{:02}", r / 3600, (r % 3600) / 60, r % 60)
}

/// The built-in sweeps (`presets/sweeps/*.toml`).
pub const BUILTIN_SWEEPS: &[(&str, &str)] = &[
    ("tiny", include_str!("../../presets/sweeps/tiny.toml")),
    ("friction-amplitude", include_str!("../../presets/sweeps/friction-amplitude.toml")),
    ("paper-lite-fig1", include_str!("../../presets/sweeps/paper-lite-fig1.toml")),
    ("paper-lite-fig2", include_str!("../../presets/sweeps/paper-lite-fig2.toml")),
    ("paper-lite-fig3", include_str!("../../presets/sweeps/paper-lite-fig3.toml")),
    ("paper-lite-fig2-long", include_str!("../../presets/sweeps/paper-lite-fig2-long.toml")),
    (
        "paper-lite-fig2-threshold",
        include_str!("../../presets/sweeps/paper-lite-fig2-threshold.toml"),
    ),
    (
        "paper-lite-kappa-amplitude",
        include_str!("../../presets/sweeps/paper-lite-kappa-amplitude.toml"),
    ),
    (
        "paper-lite-preshear-fixed",
        include_str!("../../presets/sweeps/paper-lite-preshear-fixed.toml"),
    ),
    (
        "paper-lite-preshear-steady",
        include_str!("../../presets/sweeps/paper-lite-preshear-steady.toml"),
    ),
    (
        "paper-lite-preshear-steady-long",
        include_str!("../../presets/sweeps/paper-lite-preshear-steady-long.toml"),
    ),
    ("paper-fig2", include_str!("../../presets/sweeps/paper-fig2.toml")),
    ("paper-fig3", include_str!("../../presets/sweeps/paper-fig3.toml")),
];

/// The text of a built-in sweep.
pub fn builtin_sweep(name: &str) -> Option<&'static str> {
    BUILTIN_SWEEPS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_presheared_preparation_is_allowed_what_it_was_measured_to_take() {
        // docs/MODEL-NOTES.md, "The settling after the pre-shear": the paper's scene at N = 100
        // took 1.52×10⁷ steps of pre-shear and then 1.09×10⁷ (settling at 10³, the preset's
        // choice) or 9.08×10⁷ (at the target 3×10⁴) steps; the demo's scene at N = 200 took
        // 5×10⁵ of pre-shear and 3.5–6.1×10⁶ of settling. The allowance covers each within 2×.
        let cases = [
            ("fig1-frictional-presheared", vec!["particles.count=100"], 1.52e7 + 1.09e7),
            (
                "fig1-frictional-presheared",
                vec!["particles.count=100", "preparation.resettle_stiffness=3e4"],
                1.52e7 + 9.08e7,
            ),
            ("demo", vec![], 5.0e5 + 6.1e6),
        ];
        for (name, sets, measured) in cases {
            let sets: Vec<String> = sets.into_iter().map(String::from).collect();
            let preset = resolve_preset(Some(name), &sets).unwrap();
            let allowed = estimated_preparation_steps(&preset);
            assert!(
                allowed >= measured && allowed <= 2.0 * measured + PREPARATION_STEPS,
                "{name} {sets:?}: allowed {allowed:.3e} steps, measured {measured:.3e}"
            );
        }
        let random = resolve_preset(Some("fig1-frictional-random"), &[]).unwrap();
        assert_eq!(estimated_preparation_steps(&random), PREPARATION_STEPS);
    }

    #[test]
    fn built_in_sweeps_resolve() {
        for (name, text) in BUILTIN_SWEEPS {
            let spec = SweepSpec::parse(text, name).unwrap_or_else(|e| panic!("{name}: {e}"));
            let points = spec.points(&spec.base_ref(None), &[]).unwrap();
            assert!(!points.is_empty(), "{name}");
        }
    }

    #[test]
    fn grid_times_zip_times_seeds_with_names() {
        let spec = SweepSpec::parse(
            r#"base = "quick"
            seeds = [1, 2]
            [grid]
            "particles.friction" = [0.0, 0.4]
            [zip]
            "drive.strain_amplitude" = [0.1, 1.0]
            "drive.viscous_number" = [0.1, 0.01]"#,
            "t",
        )
        .unwrap();
        let points = spec.points("quick", &["run.strain=0.4".into()]).unwrap();
        assert_eq!(points.len(), 2 * 2 * 2);
        let (p, preset) = &points[3];
        assert_eq!(p.index, 3);
        assert_eq!(p.name, "friction=0.0_strain_amplitude=1.0_viscous_number=0.01_seed=2");
        assert_eq!(preset.particles.friction, 0.0);
        assert_eq!(preset.drive.strain_amplitude, 1.0);
        assert_eq!(preset.drive.viscous_number, 0.01);
        assert_eq!(preset.seed, 2);
        assert_eq!(preset.run.strain, 0.4);
        let names: std::collections::BTreeSet<_> = points.iter().map(|(p, _)| &p.name).collect();
        assert_eq!(names.len(), points.len(), "names are unique");
    }

    #[test]
    fn bad_specs_name_what_is_wrong() {
        let err = |text: &str| {
            SweepSpec::parse(text, "t").and_then(|s| s.points("quick", &[])).unwrap_err().0
        };
        assert!(
            err("base = \"quick\"\n[grid]\n\"particles.friction\" = [-1.0]")
                .contains("particles.friction")
        );
        assert!(err("base = \"quick\"\n[grid]\n\"particles.nope\" = [1]").contains("nope"));
        assert!(
            err("base = \"quick\"\n[zip]\n\"a.b\" = [1]\n\"a.c\" = [1, 2]")
                .contains("equal lengths")
        );
        assert!(err("base = \"quick\"\nbogus = 1").contains("bogus"));
        assert!(err("base = \"quick\"\n[set]\n\"output.png\" = \"x\"").contains("data only"));
        assert!(err("base = \"quick\"\n[slurm]\ntime = \"soon\"").contains("slurm.time"));
    }

    #[test]
    fn slurm_times_round_trip() {
        assert_eq!(parse_slurm_time("02:00:00"), Some(7200));
        assert_eq!(parse_slurm_time("1-00:00:01"), Some(86_401));
        assert_eq!(parse_slurm_time("90"), Some(5400));
        assert_eq!(parse_slurm_time("5:30"), Some(330));
        assert_eq!(parse_slurm_time("x"), None);
        assert_eq!(format_slurm_time(86_401 + 3600), "1-01:00:01");
        assert_eq!(parse_slurm_time(&format_slurm_time(12_345)), Some(12_345));
    }
}
