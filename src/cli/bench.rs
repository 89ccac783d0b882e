//! `arrest bench`: throughput of the full model under oscillatory shear.
//!
//! Each case prepares (untimed, cached under `--cache`) a dense sheared packing — a random
//! packing compressed with the fast schedule, pre-sheared at J = 0.1 with soft contacts and
//! stiffened to the target — then runs oscillatory shear at γ0 = 0.1, J' = 0.1 for a short
//! untimed warm-up and `--steps` timed steps, and prints one JSON object per case on stdout:
//! `particles`, `aspect_ratio`, `friction`, `threads`, `steps`, `wall_secs`,
//! `particle_steps_per_sec` (mobile particles × steps / wall time; with `--reference-msteps X`
//! also `reference_ratio`, its ratio to X million, e.g. LAMMPS run beside), `mean_contacts` (contacts per
//! force evaluation) and a `profile` of where the time went. Options take comma-separated lists;
//! the cases are their product. Large N (multiples of 1000 above 2000) are made by replicating
//! a prepared 1000-particle packing along the periodic x direction.

use super::{UsageError, with_threads};
use crate::core::params::DragLaw;
use crate::core::preparation::{self, PackingSpec, ScheduleOptions};
use crate::core::{Drive, ModelParams, System};
use crate::io::state_file::{self, StateFile};
use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

/// Options of `arrest bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Numbers of mobile particles N.
    #[arg(long, value_delimiter = ',', default_value = "1000")]
    pub particles: Vec<usize>,
    /// Aspect ratios α (1 = discs).
    #[arg(long, value_delimiter = ',', default_value = "3")]
    pub aspect_ratio: Vec<f64>,
    /// Friction coefficients μp.
    #[arg(long, value_delimiter = ',', default_value = "0.4")]
    pub friction: Vec<f64>,
    /// Thread counts.
    #[arg(long, value_delimiter = ',', default_value = "1")]
    pub threads: Vec<std::num::NonZeroUsize>,
    /// Timed steps per repetition.
    #[arg(long, default_value_t = 2000)]
    pub steps: u64,
    /// Timed repetitions per case (the machine is shared: the median is reported, with the
    /// slowest and fastest).
    #[arg(long, default_value_t = 5)]
    pub repeat: usize,
    /// Contact stiffness k_n/P.
    #[arg(long, default_value_t = 3e4)]
    pub stiffness: f64,
    /// Seed of the packing.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Verlet-list skin (d̄) during the timed run (default: the model's).
    #[arg(long)]
    pub skin: Option<f64>,
    /// A reference throughput in million particle-steps/s (e.g. LAMMPS `in.discs2d` run beside
    /// on the same core): each case then reports `reference_ratio` = its median / this.
    #[arg(long, value_name = "X")]
    pub reference_msteps: Option<f64>,
    /// Alternate the two code paths of an A/B build (feature `ab`, `core::ab`) over the
    /// repetitions (A B B A …) and report their summed times and counts (`ab`) and the ratio
    /// of their mean times per repetition, `a_over_b`.
    #[arg(long)]
    pub ab: bool,
    /// Where prepared packings are cached.
    #[arg(long, default_value = ".arrest-cache")]
    pub cache: PathBuf,
    /// Benchmark rendering instead of stepping: frame sizes WxH (e.g. 1280x720,1920x1080). Each
    /// case renders `--frames` frames of the packing off-screen (with readback), then renders
    /// and encodes them to an H.264 MP4 through ffmpeg, and reports frames/s of both.
    #[cfg(feature = "render")]
    #[arg(long, value_delimiter = ',', value_name = "WxH")]
    pub render: Vec<String>,
    /// Frames per rendering case.
    #[cfg(feature = "render")]
    #[arg(long, default_value_t = 120)]
    pub frames: u32,
}

/// Frames/s of off-screen rendering (with readback) and of rendering + MP4 encoding.
#[cfg(feature = "render")]
fn render_case(
    args: &BenchArgs,
    n: usize,
    alpha: f64,
    mu: f64,
    size: &str,
) -> Result<serde_json::Value> {
    use crate::measure::frame::{CaptureOptions, FrameInfo, FrameSnapshot};
    use crate::render::{ColourMode, SceneStyle, offscreen::Offscreen};
    let (w, h) = crate::scene::preset::parse_size(size)
        .map_err(|e| UsageError(format!("--render {size}: {e}")))?;
    let mut system = packing(args, n, alpha, mu)?;
    let info = FrameInfo { label: format!("N = {n}"), friction: mu, ..FrameInfo::default() };
    let options = CaptureOptions { contacts: true, forces: false };
    let frame = FrameSnapshot::capture(system.evaluated(), options, info);
    let style = SceneStyle { colour: ColourMode::Orientation, forces: false };
    let mut off = Offscreen::new([w, h])?;
    off.render(&[(&frame, style)])?; // warm-up (pipelines, glyph atlas)
    let frames = args.frames.max(1);
    let start = Instant::now();
    for _ in 0..frames {
        off.render(&[(&frame, style)])?;
    }
    let render_secs = start.elapsed().as_secs_f64();
    let movie =
        std::env::temp_dir().join(format!("arrest-bench-{}-{n}-{w}x{h}.mp4", std::process::id()));
    let mut writer = crate::io::mp4::Mp4Writer::start(&movie, [w, h], 30)?;
    let start = Instant::now();
    for _ in 0..frames {
        let rgba = off.render(&[(&frame, style)])?;
        writer.write_frame(rgba)?;
    }
    writer.finish()?;
    let encode_secs = start.elapsed().as_secs_f64();
    let _ = std::fs::remove_file(&movie);
    Ok(json!({
        "particles": n,
        "aspect_ratio": alpha,
        "size": format!("{w}x{h}"),
        "frames": frames,
        "adapter": off.adapter(),
        "render_fps": frames as f64 / render_secs,
        "render_encode_fps": frames as f64 / encode_secs,
    }))
}

/// Steps of oscillatory shear run before timing starts.
const WARM_UP_STEPS: u64 = 200;
/// Viscous number of the pre-shear.
const PRESHEAR_VISCOUS_NUMBER: f64 = 0.1;
/// Accumulated strain of the pre-shear.
const PRESHEAR_STRAIN: f64 = 0.5;
/// Size of the packing that large benchmarks replicate.
const REPLICATED_BASE: usize = 1000;

fn bench_schedule_options() -> ScheduleOptions {
    // The benchmark packings stay those of the first measurements: pre-sheared at k_n/P = 10³.
    ScheduleOptions {
        settle_max_time_t0: 5e3,
        preshear_stiffness: 1e3,
        ..ScheduleOptions::default()
    }
}

/// A dense sheared packing for (N, α, μ), from the cache or freshly prepared.
fn packing(args: &BenchArgs, n: usize, alpha: f64, mu: f64) -> Result<System> {
    let params = ModelParams {
        aspect_ratio: alpha,
        friction: mu,
        stiffness: args.stiffness,
        // The benchmark scenes stay those of every table in docs/BENCHMARKS.md (prepared under
        // the printed drag, the default until 2026-12-20): the cost of a step does not depend
        // on the drag law, which only scales precomputed mobilities.
        drag_law: DragLaw::AsPrinted,
        ..ModelParams::default()
    };
    if n > 2 * REPLICATED_BASE && n.is_multiple_of(REPLICATED_BASE) {
        let base = packing(args, REPLICATED_BASE, alpha, mu)?;
        return preparation::replicate_x(&base, n / REPLICATED_BASE)
            .context("replicating the packing");
    }
    std::fs::create_dir_all(&args.cache)
        .with_context(|| format!("creating {}", args.cache.display()))?;
    let path = args
        .cache
        .join(format!("bench-n{n}-a{alpha}-mu{mu}-k{}-s{}.state", args.stiffness, args.seed));
    if let Some(file) = state_file::load_cached(&path) {
        let mut system = System::from_state(file.state)?;
        system.set_live(crate::core::LiveChange { friction: Some(mu), ..Default::default() })?;
        return Ok(system);
    }
    eprintln!(
        "bench: preparing a sheared packing of {n} particles (α = {alpha}, μp = {mu}); cached in {}",
        path.display()
    );
    let spec = PackingSpec { count: n, aspect_ratio: alpha, polydispersity: 0.5, seed: args.seed };
    let opts = bench_schedule_options();
    let (system, record) = preparation::prepare_presheared(
        &params,
        &spec,
        PRESHEAR_VISCOUS_NUMBER,
        preparation::PreshearStop::Strain(PRESHEAR_STRAIN),
        &opts,
        &mut |_| true,
    )?;
    state_file::save(
        &path,
        &StateFile { state: system.to_state(), preparation: Some(record), run: None },
    )?;
    Ok(system)
}

fn run_case(
    args: &BenchArgs,
    n: usize,
    alpha: f64,
    mu: f64,
    threads: std::num::NonZeroUsize,
) -> Result<serde_json::Value> {
    let mut system = packing(args, n, alpha, mu)?;
    let skin = args.skin.unwrap_or(ModelParams::default().skin);
    system.set_params(ModelParams { skin, ..system.params().clone() })?;
    system.set_drive(Drive::Oscillatory { strain_amplitude: 0.1, viscous_number: 0.1 })?;
    let steps = args.steps;
    let repeat = args.repeat.max(1);
    with_threads(Some(threads), || -> Result<serde_json::Value> {
        system.run(WARM_UP_STEPS)?;
        let mut runs = Vec::with_capacity(repeat);
        // Summed times and repetitions of the A and B paths (`--ab`: repetitions alternate
        // them; an odd count gives one path a repetition more, hence the means).
        let mut ab_secs = [0.0_f64; 2];
        let mut ab_runs = [0_u32; 2];
        for r in 0..repeat {
            // A B B A: a slow drift of the host's speed falls on both alike.
            let variant = if args.ab { [0, 1, 1, 0][r % 4] } else { 0 };
            #[cfg(feature = "ab")]
            crate::core::ab::set_variant(variant as u8);
            system.reset_counters();
            let start = Instant::now();
            system.run(steps)?;
            let secs = start.elapsed().as_secs_f64();
            ab_secs[variant] += secs;
            ab_runs[variant] += 1;
            runs.push((secs, *system.counters(), system.pair_count()));
        }
        runs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let ab = args.ab.then(|| {
            let mean = |v: usize| ab_secs[v] / f64::from(ab_runs[v].max(1));
            json!({
                "a_secs": ab_secs[0],
                "b_secs": ab_secs[1],
                "a_runs": ab_runs[0],
                "b_runs": ab_runs[1],
                "a_over_b": mean(0) / mean(1),
            })
        });
        let (wall, c, pairs) = runs[runs.len() / 2];
        let rate = |w: f64| n as f64 * steps as f64 / w;
        let stages = system.params().integrator.stages() as f64;
        let evaluations = steps as f64 * stages;
        let mean_contacts = c.contact_evaluations as f64 / evaluations;
        let accounted = c.pair_secs + c.particle_secs + c.spring_secs + c.rebuild_secs;
        Ok(json!({
            "particles": n,
            "aspect_ratio": alpha,
            "friction": mu,
            "stiffness": args.stiffness,
            "threads": threads.get(),
            "steps": steps,
            "repeat": repeat,
            "wall_secs": wall,
            "particle_steps_per_sec": rate(wall),
            "particle_steps_per_sec_min": rate(runs[runs.len() - 1].0),
            "particle_steps_per_sec_max": rate(runs[0].0),
            "mean_contacts": mean_contacts,
            "contacts_per_particle": 2.0 * mean_contacts / n as f64,
            "pairs": pairs,
            "wall_particles": system.n_total() - n,
            "integrator": "heun",
            "skin": skin,
            "ab": ab,
            "profile": {
                "pair_secs": c.pair_secs,
                "particle_secs": c.particle_secs,
                "spring_secs": c.spring_secs,
                "rebuild_secs": c.rebuild_secs,
                "other_secs": (wall - accounted).max(0.0),
                "rebuilds": c.rebuilds,
                "pair_ns_per_pair_evaluation": 1e9 * c.pair_secs / c.pair_evaluations.max(1) as f64,
            },
        }))
    })?
}

/// Add `reference_msteps` and `reference_ratio` (the case's median throughput over `reference`
/// million particle-steps/s) to a case's JSON.
fn add_reference(result: &mut serde_json::Value, reference: f64) {
    let rate = result["particle_steps_per_sec"].as_f64().unwrap_or(f64::NAN);
    result["reference_msteps"] = json!(reference);
    result["reference_ratio"] = json!(rate / (reference * 1e6));
}

/// Run the benchmark cases.
pub fn run(args: BenchArgs) -> Result<()> {
    if let Some(x) = args.reference_msteps
        && !(x > 0.0 && x.is_finite())
    {
        return Err(UsageError(format!("--reference-msteps {x}: must be > 0")).into());
    }
    if args.ab && !cfg!(feature = "ab") {
        return Err(UsageError(
            "--ab: this build has one code path; build with `--features ab` for an A/B".into(),
        )
        .into());
    }
    if args.ab && args.repeat < 2 {
        return Err(
            UsageError("--ab needs --repeat of at least 2 (A and B alternate)".into()).into()
        );
    }
    for &n in &args.particles {
        if n < 1 {
            return Err(UsageError("--particles must be at least 1".into()).into());
        }
    }
    for &a in &args.aspect_ratio {
        if !(1.0..=10.0).contains(&a) {
            return Err(UsageError(format!("--aspect-ratio {a} is outside 1 ≤ α ≤ 10")).into());
        }
    }
    for &m in &args.friction {
        if !(m >= 0.0 && m.is_finite()) {
            return Err(UsageError(format!("--friction {m} must be ≥ 0")).into());
        }
    }
    if args.steps == 0 {
        return Err(UsageError("--steps must be at least 1".into()).into());
    }
    #[cfg(feature = "render")]
    if !args.render.is_empty() {
        for &n in &args.particles {
            for size in &args.render {
                println!(
                    "{}",
                    render_case(&args, n, args.aspect_ratio[0], args.friction[0], size)?
                );
            }
        }
        return Ok(());
    }
    for &n in &args.particles {
        for &alpha in &args.aspect_ratio {
            for &mu in &args.friction {
                for &threads in &args.threads {
                    let mut result = run_case(&args, n, alpha, mu, threads)?;
                    if let Some(reference) = args.reference_msteps {
                        add_reference(&mut result, reference);
                    }
                    println!("{result}");
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reference_ratio_is_the_median_over_the_reference() {
        let mut case = json!({ "particle_steps_per_sec": 3.19e6 });
        add_reference(&mut case, 9.35);
        assert_eq!(case["reference_msteps"], json!(9.35));
        let ratio = case["reference_ratio"].as_f64().unwrap();
        assert!((ratio - 3.19 / 9.35).abs() < 1e-12, "{ratio}");
    }
}
