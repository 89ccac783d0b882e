//! `arrest run [PRESET] [--out DIR] [--set K=V]... [--threads N] [--resume DIR]`: run a scene
//! headlessly and write its data (see [`crate::headless::run`]). `arrest presets`: list the
//! built-in scenes.

use super::UsageError;
use crate::headless::run::{self, RunRequest};
use crate::scene::Preset;
use crate::scene::builtin::{BUILTIN, DEFAULT_PRESET, builtin};
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// Options of `arrest run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// A built-in preset name (`arrest presets`) or a TOML file; default: `quick`.
    pub preset: Option<String>,
    /// Output directory (default: out/<preset name>). Must not already hold a run.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a preset key, e.g. --set particles.friction=0 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Continue the run in DIR from its last checkpoint.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["preset", "out", "set"])]
    pub resume: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Directory caching prepared packings (reused by presets with the same preparation).
    #[arg(long, default_value = ".arrest-cache")]
    pub cache: PathBuf,
    /// Do not use or fill the preparation cache.
    #[arg(long)]
    pub no_cache: bool,
}

/// Resolve a preset name or path, apply overrides and validate; errors are usage errors.
pub fn resolve_preset(name: Option<&str>, overrides: &[String]) -> Result<Preset> {
    let name = name.unwrap_or(DEFAULT_PRESET);
    let (text, origin) = match builtin(name) {
        Some(text) => (text.to_string(), format!("built-in preset `{name}`")),
        None => {
            let path = PathBuf::from(name);
            if !path.exists() {
                return Err(UsageError(format!(
                    "no built-in preset or file named `{name}` (`arrest presets` lists the built-in ones)"
                ))
                .into());
            }
            let text = std::fs::read_to_string(&path)
                .map_err(|e| UsageError(format!("cannot read preset {}: {e}", path.display())))?;
            (text, format!("preset file {}", path.display()))
        }
    };
    Preset::from_toml(&text, overrides).map_err(|e| UsageError(format!("{origin}: {e}")).into())
}

/// Run `arrest run`.
pub fn run(args: RunArgs) -> Result<()> {
    if let Some(t) = args.threads {
        if t == 0 {
            return Err(UsageError("--threads must be at least 1".into()).into());
        }
    }
    let cache = if args.no_cache { None } else { Some(args.cache.clone()) };
    let stats = if let Some(dir) = &args.resume {
        if !dir.join("checkpoint.bin").exists() {
            return Err(
                UsageError(format!("{} holds no checkpoint to resume", dir.display())).into()
            );
        }
        let stats = run::resume(dir, args.threads, args.quiet, Vec::new())?;
        eprintln!("resumed run in {} finished", dir.display());
        stats
    } else {
        let preset = resolve_preset(args.preset.as_deref(), &args.set)?;
        let out = args.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&preset.name));
        let req = RunRequest {
            preset,
            out: out.clone(),
            threads: args.threads,
            quiet: args.quiet,
            cache,
        };
        let stats = run::start(req, Vec::new())?;
        eprintln!("run finished: {}", out.display());
        stats
    };
    if !args.quiet {
        eprintln!("{} steps in {:.1} s on {} threads", stats.steps, stats.wall_secs, stats.threads);
    }
    Ok(())
}

/// Options of `arrest presets`.
#[derive(Debug, Args)]
pub struct PresetsArgs {
    /// Print the TOML of this preset instead of the list.
    #[arg(long, value_name = "NAME")]
    pub show: Option<String>,
}

/// Run `arrest presets`.
pub fn presets(args: PresetsArgs) -> Result<()> {
    if let Some(name) = args.show {
        let text =
            builtin(&name).ok_or_else(|| UsageError(format!("no built-in preset `{name}`")))?;
        print!("{text}");
        return Ok(());
    }
    for (name, text) in BUILTIN {
        let p = Preset::parse(text)?;
        let default = if *name == DEFAULT_PRESET { " (default)" } else { "" };
        println!("{name}{default}\n    {}\n", p.description);
    }
    Ok(())
}
