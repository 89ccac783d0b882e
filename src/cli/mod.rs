//! The `arrest` command line: subcommands and their options. Each subcommand lives in its own
//! module and returns `anyhow::Result`; `main` turns errors into a one-line message and an exit
//! code (2 for bad input, 1 for failures while running).

pub mod accuracy;
pub mod bench;
pub mod compare;
#[cfg(feature = "render")]
pub mod demo;
pub mod figure;
pub mod run;
#[cfg(feature = "render")]
pub mod snapshot;
pub mod sweep;
#[cfg(feature = "gui")]
pub mod view;

use clap::{Parser, Subcommand};

/// Simulator, viewer and movie maker for dense suspensions of elliptical particles under
/// oscillatory shear.
#[derive(Debug, Parser)]
#[command(name = "arrest", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// The demonstration of orientational arrest: frictionless vs frictional ellipses side by
    /// side (writes demo.mp4, demo.rrd, demo.png and both runs' data).
    #[cfg(feature = "render")]
    Demo(demo::DemoArgs),
    /// Run a scene headlessly and write its data (timeseries, cycles, summary, states).
    Run(run::RunArgs),
    /// List the built-in scene presets.
    Presets(run::PresetsArgs),
    /// Time oscillatory shear of a dense packing and print one JSON object per case.
    Bench(bench::BenchArgs),
    /// Work-precision study of a scene: error against run time for Heun and Euler over δt and
    /// k_n/P (writes accuracy.csv, accuracy.json, accuracy.png/svg).
    Accuracy(accuracy::AccuracyArgs),
    /// Steady values of finished runs side by side: a Markdown table and a figure against J.
    Compare(compare::CompareArgs),
    /// A campaign of runs (the product of parameter lists × seeds), locally N at once or as a
    /// Slurm job array; `--status DIR` reports it, results.csv has one row per point.
    Sweep(sweep::SweepArgs),
    /// One of the paper's figures drawn from sweep results (PNG, SVG and the numbers as CSV).
    Figure(figure::FigureArgs),
    /// Render a saved state to a PNG.
    #[cfg(feature = "render")]
    Snapshot(snapshot::SnapshotArgs),
    /// The interactive viewer: live orientational arrest with γ0 and μp on sliders (no preset:
    /// frictionless vs frictional side by side).
    #[cfg(feature = "gui")]
    View(view::ViewArgs),
}

/// The preparation-cache options every preparing command shares.
#[derive(Debug, clap::Args)]
pub struct CacheArgs {
    /// Directory caching prepared packings (reused by presets with the same preparation, built
    /// from the same git revision).
    #[arg(long, default_value = ".arrest-cache")]
    pub cache: std::path::PathBuf,
    /// Do not use or fill the preparation cache.
    #[arg(long)]
    pub no_cache: bool,
}

impl CacheArgs {
    /// The cache directory, unless turned off.
    pub fn dir(&self) -> Option<std::path::PathBuf> {
        (!self.no_cache).then(|| self.cache.clone())
    }
}

pub use crate::scene::UsageError;

/// Colour modes on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ColourArg {
    /// Cyclic orientation map.
    Orientation,
    /// Contact-number palette.
    Contacts,
    /// Plain.
    None,
}

impl From<ColourArg> for crate::scene::ColourMode {
    fn from(c: ColourArg) -> Self {
        match c {
            ColourArg::Orientation => crate::scene::ColourMode::Orientation,
            ColourArg::Contacts => crate::scene::ColourMode::Contacts,
            ColourArg::None => crate::scene::ColourMode::None,
        }
    }
}

impl ColourArg {
    /// The preset's spelling (`output.colour`).
    pub fn name(self) -> &'static str {
        match self {
            ColourArg::Orientation => "orientation",
            ColourArg::Contacts => "contacts",
            ColourArg::None => "none",
        }
    }
}

/// Integrators on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum IntegratorArg {
    /// Heun (second order; the paper's).
    Heun,
    /// Forward Euler (first order; for comparison).
    Euler,
}

impl From<IntegratorArg> for crate::core::Integrator {
    fn from(m: IntegratorArg) -> Self {
        match m {
            IntegratorArg::Heun => crate::core::Integrator::Heun,
            IntegratorArg::Euler => crate::core::Integrator::Euler,
        }
    }
}

/// Run a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        #[cfg(feature = "render")]
        Command::Demo(args) => demo::run(args),
        Command::Run(args) => run::run(args),
        Command::Presets(args) => presets_cmd(args),
        Command::Bench(args) => bench::run(args),
        Command::Accuracy(args) => accuracy::run(args),
        Command::Compare(args) => compare::run(args),
        Command::Sweep(args) => sweep::run(args),
        Command::Figure(args) => figure::run(args),
        #[cfg(feature = "render")]
        Command::Snapshot(args) => snapshot::run(args),
        #[cfg(feature = "gui")]
        Command::View(args) => view::run(args),
    }
}

fn presets_cmd(args: run::PresetsArgs) -> anyhow::Result<()> {
    run::presets(args)
}

/// Run `f` on a rayon pool with `threads` threads (all cores if None).
pub fn with_threads<T: Send>(
    threads: Option<std::num::NonZeroUsize>,
    f: impl FnOnce() -> T + Send,
) -> anyhow::Result<T> {
    crate::driver::with_pool(threads.map(std::num::NonZeroUsize::get), f)
}
