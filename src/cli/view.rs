//! `arrest view [PRESET]`: the interactive viewer (see [`crate::viewer`]).

use anyhow::Result;
use clap::Args;

/// Options of `arrest view`.
#[derive(Debug, Args)]
pub struct ViewArgs {
    /// A built-in preset (`arrest presets` lists them) or a preset file; none opens the
    /// frictionless vs frictional comparison.
    pub preset: Option<String>,
    /// The preparation cache (`--cache`, `--no-cache`).
    #[command(flatten)]
    pub cache: super::CacheArgs,
    /// Override a preset key, e.g. `--set particles.count=100` (repeatable; applies to both
    /// scenes of the comparison).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

/// Run `arrest view`.
pub fn run(args: ViewArgs) -> Result<()> {
    crate::viewer::run(crate::viewer::ViewOptions {
        preset: args.preset,
        cache: args.cache.dir(),
        sets: args.sets,
    })
}
