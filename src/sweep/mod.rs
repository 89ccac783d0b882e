//! `arrest sweep`: a campaign of runs, on this machine or as a Slurm job array.
//!
//! A sweep directory holds
//! - `sweep.json`, the manifest: the spec, the base preset, the arrest version and git
//!   revision, every point (its overrides and directory) and, as last seen, its state;
//! - `points/NAME/`, one `arrest run` directory per point (named by its varied values and seed),
//!   with `running.json` while it runs and `point.json` if it failed;
//! - `results.csv`, one row per point ([`results`]);
//! - `cache/`, the prepared states the points share; `slurm/`, the job script and logs.
//!
//! Every point is executed by [`point::run_point`] (`arrest sweep --point I DIR`), locally as a
//! child process (N at once) or as a Slurm array task, so both paths run the same code and
//! write the same files. Rerunning a sweep keeps finished points, resumes half-done ones from
//! their checkpoints and starts the rest.

pub mod figure;
pub mod local;
pub mod point;
pub mod results;
pub mod slurm;
pub mod spec;

pub use spec::{Point, SweepSpec};

use crate::io::state_file::write_atomic;
use crate::scene::UsageError;
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Where a point stands, from its directory (and, for Slurm, the queue).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PointState {
    /// Not started.
    Pending,
    /// Waiting in the Slurm queue.
    Queued,
    /// Started and interrupted: resumes from its checkpoint.
    Partial,
    /// Running now (a live process on this host, or a running Slurm task).
    Running,
    /// Stopped with an error (`point.json`); not rerun.
    Failed,
    /// Finished (`summary.json`).
    Done,
}

impl PointState {
    /// The state as read from a point's directory alone (a running mark counts only if its
    /// process is alive on this host; Slurm tasks are checked by [`slurm::queue_states`]).
    pub fn of_dir(dir: &Path) -> PointState {
        if dir.join("summary.json").exists() {
            return PointState::Done;
        }
        if dir.join("point.json").exists() {
            return PointState::Failed;
        }
        if let Some(mark) = read_running(dir)
            && mark.host == point::host_name()
            && process_alive(mark.pid)
        {
            return PointState::Running;
        }
        if dir.join("checkpoint.bin").exists() || dir.join("timeseries.csv").exists() {
            PointState::Partial
        } else {
            PointState::Pending
        }
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            PointState::Pending => "pending",
            PointState::Queued => "queued",
            PointState::Partial => "partial",
            PointState::Running => "running",
            PointState::Failed => "failed",
            PointState::Done => "done",
        }
    }
}

/// Whether process `pid` runs on this host (exists and is not a zombie).
fn process_alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // The state is the first field after the parenthesised command name.
        Ok(stat) => stat
            .rsplit_once(')')
            .is_some_and(|(_, rest)| !rest.trim_start().starts_with(['Z', 'X'])),
        Err(_) => false,
    }
}

fn read_running(dir: &Path) -> Option<point::RunningMark> {
    let text = std::fs::read_to_string(dir.join("running.json")).ok()?;
    serde_json::from_str(&text).ok()
}

/// `sweep.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    /// The spec as given.
    pub spec: SweepSpec,
    /// The base preset as resolved (a built-in name or an absolute path).
    pub base: String,
    /// The `--set` overrides applied to every point.
    pub sets: Vec<String>,
    /// `arrest` version and the git revision it was built from.
    pub arrest_version: String,
    /// Git revision of the build (empty if built outside a git checkout).
    pub git_revision: String,
    /// The points.
    pub points: Vec<Point>,
    /// Each point's state when last looked at (same order as `points`).
    pub states: Vec<PointState>,
    /// Slurm job ids submitted for this sweep, oldest first.
    #[serde(default)]
    pub slurm_jobs: Vec<String>,
}

pub use crate::io::prepared::GIT_REVISION;

impl Manifest {
    /// Path of the manifest in `dir`.
    pub fn path(dir: &Path) -> PathBuf {
        dir.join("sweep.json")
    }

    /// Read `dir/sweep.json`.
    pub fn read(dir: &Path) -> Result<Manifest> {
        let path = Manifest::path(dir);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            UsageError(format!(
                "{} is not a sweep directory ({}: {e})",
                dir.display(),
                path.display()
            ))
        })?;
        serde_json::from_str(&text).with_context(|| format!("reading {}", path.display()))
    }

    /// Write it atomically ([`write_atomic`]).
    pub fn write(&self, dir: &Path) -> Result<()> {
        write_atomic(&Manifest::path(dir), &serde_json::to_vec_pretty(self)?)
    }

    /// A point's run directory.
    pub fn point_dir(&self, dir: &Path, point: &Point) -> PathBuf {
        dir.join("points").join(&point.name)
    }

    /// Every point's state from its directory, and for those with a Slurm running mark or in a
    /// submitted job, from the queue.
    pub fn refresh_states(&mut self, dir: &Path) {
        let queue = if self.slurm_jobs.is_empty() {
            Default::default()
        } else {
            slurm::queue_states(&self.slurm_jobs)
        };
        self.states = self
            .points
            .iter()
            .map(|p| {
                let local = PointState::of_dir(&self.point_dir(dir, p));
                if matches!(local, PointState::Done | PointState::Failed | PointState::Running) {
                    return local;
                }
                match queue.get(&p.index) {
                    Some(&q) => q,
                    None => local,
                }
            })
            .collect();
    }
}

/// Create a sweep directory for `spec`, or check that the one there holds the same sweep.
/// Nothing is written if any point is invalid.
pub fn open(
    spec: &SweepSpec,
    spec_dir: Option<&Path>,
    sets: &[String],
    dir: &Path,
) -> Result<Manifest> {
    let base = spec.base_ref(spec_dir);
    let base = if Path::new(&base).exists() {
        std::fs::canonicalize(&base).map(|p| p.display().to_string()).unwrap_or(base)
    } else {
        base
    };
    let points: Vec<Point> = spec.points(&base, sets)?.into_iter().map(|(p, _)| p).collect();
    if Manifest::path(dir).exists() {
        let mut old = Manifest::read(dir)?;
        if old.points != points {
            return Err(UsageError(format!(
                "{} holds a different sweep ({} points; this spec has {}): use another --out",
                dir.display(),
                old.points.len(),
                points.len()
            ))
            .into());
        }
        old.refresh_states(dir);
        return Ok(old);
    }
    std::fs::create_dir_all(dir.join("points"))
        .with_context(|| format!("creating {}", dir.display()))?;
    let mut manifest = Manifest {
        spec: spec.clone(),
        base,
        sets: sets.to_vec(),
        arrest_version: env!("CARGO_PKG_VERSION").to_string(),
        git_revision: GIT_REVISION.to_string(),
        states: vec![PointState::Pending; points.len()],
        points,
        slurm_jobs: Vec::new(),
    };
    manifest.refresh_states(dir);
    manifest.write(dir)?;
    Ok(manifest)
}

/// Counts of points per state, in a fixed order, for messages.
pub fn state_counts(states: &[PointState]) -> String {
    use PointState::*;
    let parts: Vec<String> = [Done, Running, Queued, Partial, Pending, Failed]
        .iter()
        .map(|s| (s, states.iter().filter(|x| *x == s).count()))
        .filter(|(_, n)| *n > 0)
        .map(|(s, n)| format!("{n} {}", s.name()))
        .collect();
    parts.join(", ")
}
