//! `arrest accuracy [PRESET] [--out DIR] [--set K=V]...`: the work-precision study of one scene
//! (see [`crate::headless::accuracy`]).

use super::{IntegratorArg, UsageError};
use crate::core::Integrator;
use crate::headless::accuracy::{AccuracyOptions, run_accuracy};
use crate::scene::resolve_preset;
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// Options of `arrest accuracy`.
#[derive(Debug, Args)]
pub struct AccuracyArgs {
    /// A built-in preset name or a TOML file (default: `quick`).
    pub preset: Option<String>,
    /// Output directory (default: out/accuracy-<preset name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a preset key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Methods to compare.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "heun,euler")]
    pub methods: Vec<IntegratorArg>,
    /// k_n/P values; the largest is the reference.
    #[arg(long, value_delimiter = ',', default_value = "3e4,1e4,3e3,1e3")]
    pub stiffness: Vec<f64>,
    /// δt as fractions of the estimated stability limit (the preset's δt is added).
    #[arg(long, value_delimiter = ',', default_value = "0.05,0.1,0.2,0.4,0.7,0.95")]
    pub dt_fractions: Vec<f64>,
    /// Accumulated strain of the trajectory comparison.
    #[arg(long, default_value_t = 0.002)]
    pub trajectory_strain: f64,
    /// Accumulated strain of each statistics run.
    #[arg(long, default_value_t = 2.0)]
    pub stats_strain: f64,
    /// Statistics are averaged after this accumulated strain.
    #[arg(long, default_value_t = 0.4)]
    pub stats_after: f64,
    /// Skip statistics runs longer than this many steps (the reference always runs).
    #[arg(long, default_value_t = 2e6)]
    pub stats_max_steps: f64,
    /// Settling time (t0) after changing the stiffness of the prepared start.
    #[arg(long, default_value_t = 500.0)]
    pub settle: f64,
    /// Rows run concurrently, one thread each (default: all cores).
    #[arg(long)]
    pub threads: Option<std::num::NonZeroUsize>,
    /// No progress messages.
    #[arg(long)]
    pub quiet: bool,
    /// The preparation cache (`--cache`, `--no-cache`).
    #[command(flatten)]
    pub cache: super::CacheArgs,
    /// Only redraw accuracy.png/svg of the finished study in --out from its accuracy.json.
    #[arg(long)]
    pub replot: bool,
}

/// Run `arrest accuracy`.
pub fn run(args: AccuracyArgs) -> Result<()> {
    if args.replot {
        let out = args.out.as_ref().ok_or_else(|| UsageError("--replot needs --out DIR".into()))?;
        return crate::headless::accuracy::replot(out);
    }
    let preset = resolve_preset(args.preset.as_deref(), &args.set)?;
    let methods: Vec<Integrator> = args.methods.iter().map(|&m| m.into()).collect();
    let positive = |name: &str, v: f64| -> Result<()> {
        if v > 0.0 && v.is_finite() {
            Ok(())
        } else {
            Err(UsageError(format!("{name} = {v}: allowed > 0")).into())
        }
    };
    for &k in &args.stiffness {
        positive("--stiffness", k)?;
    }
    for &f in &args.dt_fractions {
        if !(f > 0.0 && f < 1.0) {
            return Err(UsageError(format!("--dt-fractions: {f} is not in (0, 1)")).into());
        }
    }
    if args.stiffness.is_empty() || args.dt_fractions.len() < 2 || methods.is_empty() {
        return Err(UsageError(
            "--stiffness, --methods and at least two --dt-fractions are needed".into(),
        )
        .into());
    }
    positive("--trajectory-strain", args.trajectory_strain)?;
    positive("--stats-strain", args.stats_strain)?;
    positive("--settle", args.settle)?;
    if !(args.stats_after >= 0.0 && args.stats_after < args.stats_strain) {
        return Err(UsageError(format!(
            "--stats-after = {}: allowed 0 ≤ value < --stats-strain",
            args.stats_after
        ))
        .into());
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(format!("accuracy-{}", preset.name)));
    if out.join("accuracy.csv").exists() {
        return Err(UsageError(format!(
            "{} already holds an accuracy study; choose another --out",
            out.display()
        ))
        .into());
    }
    let threads = args
        .threads
        .or_else(|| std::thread::available_parallelism().ok())
        .map_or(1, std::num::NonZeroUsize::get);
    let opts = AccuracyOptions {
        methods,
        stiffness: args.stiffness,
        dt_fractions: args.dt_fractions,
        trajectory_strain: args.trajectory_strain,
        stats_strain: args.stats_strain,
        stats_after: args.stats_after,
        stats_max_steps: args.stats_max_steps,
        settle_t0: args.settle,
        threads,
        quiet: args.quiet,
        cache: args.cache.dir(),
    };
    run_accuracy(&preset, &opts, &out)
}
