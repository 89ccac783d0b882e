//! One point of a sweep, run in this process: what both a local worker (a child
//! `arrest sweep --point I DIR`) and a Slurm array task execute. It starts the point's
//! `arrest run` in `DIR/points/NAME`, or resumes it from its checkpoint, and records a failure
//! in `point.json`; while it runs, `running.json` names the host, process and Slurm task.

use super::{Manifest, PointState};
use crate::headless::run::{self, RunRequest};
use crate::scene::{UsageError, resolve_preset};
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Written while a point runs.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunningMark {
    /// Host name.
    pub host: String,
    /// Process id.
    pub pid: u32,
    /// `SLURM_ARRAY_JOB_ID_SLURM_ARRAY_TASK_ID` when run by Slurm.
    pub slurm_task: Option<String>,
}

/// Written when a point fails (a tripped guard, an I/O error): the sweep does not rerun it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FailureMark {
    /// The error, with its context.
    pub error: String,
}

/// The machine's host name (for running marks).
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into())
}

/// Run point `index` of the sweep in `dir` to its end.
pub fn run_point(dir: &Path, index: usize, quiet: bool) -> Result<()> {
    let manifest = Manifest::read(dir)?;
    let point = manifest.points.get(index).ok_or_else(|| {
        UsageError(format!(
            "{}: the sweep has {} points (0…{}), not {index}",
            dir.display(),
            manifest.points.len(),
            manifest.points.len().saturating_sub(1)
        ))
    })?;
    let pdir = manifest.point_dir(dir, point);
    match PointState::of_dir(&pdir) {
        PointState::Done => return Ok(()),
        PointState::Failed => {
            let _ = std::fs::remove_file(pdir.join("point.json"));
        }
        _ => {}
    }
    std::fs::create_dir_all(&pdir).with_context(|| format!("creating {}", pdir.display()))?;
    let slurm_task =
        match (std::env::var("SLURM_ARRAY_JOB_ID"), std::env::var("SLURM_ARRAY_TASK_ID")) {
            (Ok(j), Ok(t)) => Some(format!("{j}_{t}")),
            _ => None,
        };
    let mark = RunningMark { host: host_name(), pid: std::process::id(), slurm_task };
    std::fs::write(pdir.join("running.json"), serde_json::to_vec_pretty(&mark)?)?;
    let threads = Some(manifest.spec.threads);
    let outcome = if pdir.join("checkpoint.bin").exists() {
        run::resume(&pdir, threads, quiet, Vec::new()).map(|_| ())
    } else {
        // Killed before its first checkpoint: start again from nothing.
        for f in
            ["timeseries.csv", "cycles.csv", "halfcycles.csv", "preset.toml", "failed-state.bin"]
        {
            let _ = std::fs::remove_file(pdir.join(f));
        }
        let base = manifest.base.as_str();
        resolve_preset(Some(base), &point.sets).map_err(anyhow::Error::from).and_then(|preset| {
            let req = RunRequest {
                preset,
                out: pdir.clone(),
                threads,
                quiet,
                cache: Some(dir.join("cache")),
            };
            run::start(req, Vec::new()).map(|_| ())
        })
    };
    let _ = std::fs::remove_file(pdir.join("running.json"));
    if let Err(e) = &outcome {
        let failure = FailureMark { error: format!("{e:#}") };
        std::fs::write(pdir.join("point.json"), serde_json::to_vec_pretty(&failure)?)?;
    }
    outcome.with_context(|| format!("sweep point {index} ({})", point.name))
}
