//! `arrest run [PRESET] [--out DIR] [--set K=V]... [--threads N] [--resume DIR]`: run a scene
//! headlessly and write its data (see [`crate::headless::run`]). `arrest presets`: list the
//! built-in scenes.

use super::ColourArg;
use crate::core::stability::stability;
use crate::headless::outputs::{OutputOptions, RunOutputs};
use crate::headless::run::{self, RunRequest};
use crate::scene::Preset;
use crate::scene::builtin::{BUILTIN, DEFAULT_PRESET, builtin};
use crate::scene::{UsageError, resolve_preset};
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
    pub threads: Option<std::num::NonZeroUsize>,
    /// Continue the run in DIR from its last checkpoint.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["preset", "out", "set"])]
    pub resume: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// The preparation cache (`--cache`, `--no-cache`).
    #[command(flatten)]
    pub cache: super::CacheArgs,
    /// Write numbered PNG frames into DIR.
    #[arg(long, value_name = "DIR")]
    pub png: Option<PathBuf>,
    /// Write an MP4 movie (H.264 through ffmpeg).
    #[arg(long, value_name = "FILE")]
    pub mp4: Option<PathBuf>,
    /// Write a Rerun recording.
    #[arg(long, value_name = "FILE")]
    pub rrd: Option<PathBuf>,
    /// Write the trajectory as extended XYZ (OVITO, ASE), one frame per --frame-every.
    #[arg(long, value_name = "FILE")]
    pub dump: Option<PathBuf>,
    /// Stream the recording to a running Rerun viewer (e.g. rerun+http://127.0.0.1:9876/proxy).
    #[arg(long, value_name = "ADDR")]
    pub rrd_connect: Option<String>,
    /// Accumulated strain between frames (default 0.1).
    #[arg(long, value_name = "STRAIN")]
    pub frame_every: Option<f64>,
    /// Frames per oscillation period (instead of --frame-every).
    #[arg(long, value_name = "N")]
    pub frames_per_cycle: Option<u32>,
    /// Frame size WxH (default 1280x720).
    #[arg(long, value_name = "WxH")]
    pub size: Option<String>,
    /// Colour particles by orientation, contacts or none.
    #[arg(long)]
    pub colour: Option<ColourArg>,
    /// Draw the force network.
    #[arg(long)]
    pub forces: bool,
    /// Movie frame rate (default 30).
    #[arg(long)]
    pub fps: Option<u32>,
    /// Run even if integrator.dt is beyond the estimated stability limit.
    #[arg(long)]
    pub force: bool,
}

/// Refuse a time step beyond the estimated stability limit (docs/MODEL.md check 7) unless forced.
pub fn check_stability(preset: &Preset, force: bool) -> Result<()> {
    let s = stability(&preset.model_params());
    if s.margin >= 1.0 {
        return Ok(());
    }
    let message = format!(
        "integrator.dt = {} t0 is beyond the stability limit of {} (margin {:.3} < 1): the largest stable value is integrator.dt = {:.4}",
        preset.integrator.dt,
        preset.integrator.method.name(),
        s.margin,
        s.max_dt_over_t0
    );
    if force {
        eprintln!("warning: {message}; running anyway (--force)");
        Ok(())
    } else {
        Err(UsageError(format!("{message} (--force runs it anyway)")).into())
    }
}

/// Put the output flags into the preset's `[output]` section (flags win), so that they are
/// validated with the rest and recorded in the run's preset.toml.
fn output_overrides(args: &RunArgs) -> Vec<String> {
    let mut sets = Vec::new();
    let q = |p: &std::path::Path| format!("{:?}", p.display().to_string());
    if let Some(p) = &args.png {
        sets.push(format!("output.png={}", q(p)));
    }
    if let Some(p) = &args.mp4 {
        sets.push(format!("output.mp4={}", q(p)));
    }
    if let Some(p) = &args.rrd {
        sets.push(format!("output.rrd={}", q(p)));
    }
    if let Some(p) = &args.dump {
        sets.push(format!("output.dump={}", q(p)));
    }
    if let Some(v) = args.frame_every {
        sets.push(format!("output.frame_every={v:?}"));
    }
    if let Some(v) = args.frames_per_cycle {
        sets.push(format!("output.frames_per_cycle={v}"));
    }
    if let Some(v) = &args.size {
        sets.push(format!("output.size={v:?}"));
    }
    if let Some(v) = args.colour {
        sets.push(format!("output.colour={:?}", v.name()));
    }
    if args.forces {
        sets.push("output.forces=true".into());
    }
    if let Some(v) = args.fps {
        sets.push(format!("output.fps={v}"));
    }
    sets
}

/// Run `arrest run`.
pub fn run(args: RunArgs) -> Result<()> {
    let threads = args.threads.map(std::num::NonZeroUsize::get);
    let cache = args.cache.dir();
    let stats = if let Some(dir) = &args.resume {
        if !dir.join("checkpoint.bin").exists() {
            return Err(
                UsageError(format!("{} holds no checkpoint to resume", dir.display())).into()
            );
        }
        // Frames, movies and recordings are not continued (a movie cannot be appended to):
        // say so rather than leave them silently short.
        if let Ok(text) = std::fs::read_to_string(dir.join("preset.toml"))
            && let Ok(preset) = Preset::from_toml(&text, &[])
            && OutputOptions::from_preset(&preset).is_ok_and(|o| !o.is_empty())
        {
            eprintln!(
                "note: --resume continues the data files only; the run's [output] frames, movie \
                 and recording stop at the interruption"
            );
        }
        let stats = run::resume(dir, threads, args.quiet, Vec::new())?;
        eprintln!("resumed run in {} finished", dir.display());
        stats
    } else {
        let mut sets = args.set.clone();
        sets.extend(output_overrides(&args));
        let preset = resolve_preset(args.preset.as_deref(), &sets)?;
        check_stability(&preset, args.force)?;
        let out = args.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&preset.name));
        run::check_fresh(&out).map_err(|e| UsageError(format!("{e:#}")))?;
        let mut options = OutputOptions::from_preset(&preset)?;
        options.rrd_connect = args.rrd_connect.clone();
        let mut observers: Vec<Box<dyn run::RunObserver>> = Vec::new();
        if !options.is_empty() {
            observers.push(Box::new(RunOutputs::open(&preset, &options)?));
        }
        let req = RunRequest { preset, out: out.clone(), threads, quiet: args.quiet, cache };
        let stats = run::start(req, observers)?;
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
    println!("Built-in sweeps (`arrest sweep NAME`, `presets/sweeps/`):\n");
    for (name, text) in crate::sweep::spec::BUILTIN_SWEEPS {
        let s = crate::sweep::SweepSpec::parse(text, name)?;
        println!("{name}\n    {}\n", s.description);
    }
    Ok(())
}
