//! `arrest demo [--out DIR]`: the built-in demonstration of orientational arrest (see
//! [`crate::headless::demo`]).

use super::UsageError;
use crate::headless::demo::{DemoOptions, run_demo};
use crate::scene::preset::parse_size;
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// Options of `arrest demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output directory.
    #[arg(long, default_value = "demo-out")]
    pub out: PathBuf,
    /// Movie frame size WxH.
    #[arg(long, default_value = "1280x720")]
    pub size: String,
    /// Movie frame rate.
    #[arg(long, default_value_t = 30)]
    pub fps: u32,
    /// Override a key of the demo preset for both runs (repeatable), e.g. --set run.strain=40.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// The preparation cache (`--cache`, `--no-cache`).
    #[command(flatten)]
    pub cache: super::CacheArgs,
}

/// Run `arrest demo`.
pub fn run(args: DemoArgs) -> Result<()> {
    let size = parse_size(&args.size)
        .map_err(|allowed| UsageError(format!("--size {}: expected {allowed}", args.size)))?;
    if !(1..=240).contains(&args.fps) {
        return Err(UsageError(format!("--fps {} is outside 1–240", args.fps)).into());
    }
    let presets =
        crate::headless::demo::demo_presets(&args.set).map_err(|e| UsageError(format!("{e:#}")))?;
    let opts = DemoOptions {
        out: args.out,
        quiet: args.quiet,
        size,
        fps: args.fps,
        cache: args.cache.dir(),
    };
    run_demo(&opts, presets)
}
