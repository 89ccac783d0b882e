//! `arrest sweep SPEC [--out DIR] [--jobs N] [--slurm[=submit|script]] [--set K=V]...`,
//! `arrest sweep --status DIR` and `arrest sweep --plan SPEC` (see [`crate::sweep`]).

use super::UsageError;
use crate::sweep::local::{LocalOptions, default_jobs, point_fraction, run_local};
use crate::sweep::slurm::{self, SlurmMode, SlurmOverrides};
use crate::sweep::{self as sw, Manifest, PointState, SweepSpec, results, state_counts};
use anyhow::Result;
use clap::Args;
use std::path::{Path, PathBuf};

/// `--slurm` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SlurmArg {
    /// Write the job-array script and submit it with sbatch.
    Submit,
    /// Write the job-array script only.
    Script,
}

/// Options of `arrest sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// A sweep spec (TOML) or a built-in sweep name (`arrest presets`).
    #[arg(required_unless_present_any = ["status", "point"])]
    pub spec: Option<String>,
    /// The sweep directory (default: out/sweeps/<name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Points run at once locally (default: cores / threads per point).
    #[arg(long)]
    pub jobs: Option<std::num::NonZeroUsize>,
    /// Run through Slurm: `submit` (the default) writes the job-array script and submits it,
    /// `script` only writes it.
    #[arg(long, num_args = 0..=1, default_missing_value = "submit", value_name = "MODE")]
    pub slurm: Option<SlurmArg>,
    /// Override a preset key for every point (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Report each point's state in DIR (done, running, queued, partial, pending, failed) and
    /// refresh its results.csv.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["spec", "out", "slurm", "set", "plan"])]
    pub status: Option<PathBuf>,
    /// Print the points and the estimated cost, run nothing.
    #[arg(long)]
    pub plan: bool,
    /// Run points that failed before again.
    #[arg(long)]
    pub retry_failed: bool,
    /// Slurm wall-time limit per task (default: the spec's, else estimated).
    #[arg(long, value_name = "TIME")]
    pub time: Option<String>,
    /// Slurm partition.
    #[arg(long)]
    pub partition: Option<String>,
    /// Slurm account.
    #[arg(long)]
    pub account: Option<String>,
    /// Most Slurm array tasks at once.
    #[arg(long)]
    pub max_running: Option<u32>,
    /// No progress display.
    #[arg(long)]
    pub quiet: bool,
    /// Run one point of a sweep directory (what each local worker and Slurm task executes).
    #[arg(long, num_args = 2, value_names = ["INDEX", "DIR"], hide = true)]
    pub point: Option<Vec<String>>,
}

/// Run `arrest sweep`.
pub fn run(args: SweepArgs) -> Result<()> {
    if let Some(p) = &args.point {
        let index: usize =
            p[0].parse().map_err(|_| UsageError(format!("--point {}: not a point index", p[0])))?;
        return sw::point::run_point(Path::new(&p[1]), index, true);
    }
    if let Some(dir) = &args.status {
        return status(dir);
    }
    let name = args.spec.as_deref().unwrap_or_default();
    let (spec, spec_dir) = SweepSpec::load(name)?;
    if args.plan {
        return plan(&spec, spec_dir.as_deref(), &args.set);
    }
    let dir = args.out.clone().unwrap_or_else(|| PathBuf::from("out/sweeps").join(&spec.name));
    let manifest = sw::open(&spec, spec_dir.as_deref(), &args.set, &dir)?;
    match args.slurm {
        None => {
            let jobs = args.jobs.map_or_else(|| default_jobs(spec.threads), |n| n.get());
            let opts = LocalOptions { jobs, quiet: args.quiet, retry_failed: args.retry_failed };
            run_local(&dir, &opts)?;
        }
        Some(mode) => {
            let mode = match mode {
                SlurmArg::Submit => SlurmMode::Submit,
                SlurmArg::Script => SlurmMode::Script,
            };
            let over = SlurmOverrides {
                time: args.time.clone(),
                partition: args.partition.clone(),
                account: args.account.clone(),
                max_running: args.max_running,
            };
            let mut manifest = manifest;
            match slurm::write_script(&dir, &manifest, &over, args.retry_failed)? {
                None => eprintln!("every point of {} is finished or running", dir.display()),
                Some((script, indices)) => {
                    eprintln!("wrote {} ({} tasks)", script.display(), indices.len());
                    if mode == SlurmMode::Submit {
                        let id = slurm::submit(&script)?;
                        manifest.slurm_jobs.push(id.clone());
                        manifest.refresh_states(&dir);
                        manifest.write(&dir)?;
                        eprintln!(
                            "submitted job {id}; `arrest sweep --status {}` follows it",
                            dir.display()
                        );
                        println!("{id}");
                    }
                }
            }
        }
    }
    Ok(())
}

fn plan(spec: &SweepSpec, spec_dir: Option<&Path>, sets: &[String]) -> Result<()> {
    let points = spec.points(&spec.base_ref(spec_dir), sets)?;
    let rate = spec.slurm.throughput.unwrap_or(crate::sweep::spec::DEFAULT_THROUGHPUT);
    let mut total = 0.0;
    println!("{:>5}  {:<60} {:>10} {:>12}", "index", "point", "strain", "core-hours");
    for (p, _) in &points {
        let hours = p.estimated_particle_steps / rate / 3600.0;
        total += hours;
        println!("{:>5}  {:<60} {:>10} {:>12.2}", p.index, p.name, p.strain, hours);
    }
    println!(
        "{} points, about {total:.1} core-hours at {:.1e} particle-steps/s per thread \
         (preparations included: {:.0e} steps for a random packing, the pre-shear and the \
         settling after it for a pre-sheared one; set slurm.throughput from `arrest bench`)",
        points.len(),
        rate,
        crate::sweep::spec::PREPARATION_STEPS
    );
    Ok(())
}

fn status(dir: &Path) -> Result<()> {
    let mut manifest = Manifest::read(dir)?;
    manifest.refresh_states(dir);
    manifest.write(dir)?;
    results::write(dir, &manifest)?;
    println!("{:>5}  {:<9} {:>5}  point", "index", "state", "done");
    for (p, s) in manifest.points.iter().zip(&manifest.states) {
        let done = match s {
            PointState::Done => "100%".to_string(),
            _ => point_fraction(&manifest.point_dir(dir, p), p.strain)
                .map(|f| format!("{:.0}%", 100.0 * f))
                .unwrap_or_else(|| "-".into()),
        };
        println!("{:>5}  {:<9} {:>5}  {}", p.index, s.name(), done, p.name);
    }
    println!(
        "{}: {} ({} points); results in {}",
        manifest.spec.name,
        state_counts(&manifest.states),
        manifest.points.len(),
        dir.join("results.csv").display()
    );
    Ok(())
}
