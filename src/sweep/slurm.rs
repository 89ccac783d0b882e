//! A sweep as a Slurm job array: `slurm/array.sbatch` runs one point per task
//! (`arrest sweep --point $SLURM_ARRAY_TASK_ID DIR`, which resumes a point from its checkpoint),
//! over the points that are not finished, at most `max_running` at once. The wall-time limit is
//! the spec's `slurm.time`, or estimated from the largest point's particle-steps at the spec's
//! throughput (default [`DEFAULT_THROUGHPUT`] per thread) with a factor 2 and a floor of 10
//! minutes. `squeue` tells which tasks are pending or running; without accounting storage
//! (`sacct` disabled) a finished or failed task is known from its point's directory.

use super::spec::{DEFAULT_THROUGHPUT, format_slurm_time, parse_slurm_time};
use super::{Manifest, PointState};
use crate::scene::UsageError;
use anyhow::{Context, Result, bail};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Safety factor of the estimated wall-time limit.
const TIME_FACTOR: f64 = 2.0;
/// Smallest wall-time limit asked for.
const MIN_TIME_SECS: u64 = 600;

/// What `--slurm` does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SlurmMode {
    /// Write the job script only.
    Script,
    /// Write it and submit it with `sbatch`.
    Submit,
}

/// Command-line overrides of the spec's `[slurm]` resources.
#[derive(Clone, Debug, Default)]
pub struct SlurmOverrides {
    /// `--time`.
    pub time: Option<String>,
    /// `--partition`.
    pub partition: Option<String>,
    /// `--account`.
    pub account: Option<String>,
    /// `--max-running`.
    pub max_running: Option<u32>,
}

/// Indices as Slurm's `--array` list with ranges (`0-3,5,7-8`).
pub fn array_list(indices: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut k = 0;
    while k < indices.len() {
        let start = indices[k];
        let mut end = start;
        while k + 1 < indices.len() && indices[k + 1] == end + 1 {
            k += 1;
            end = indices[k];
        }
        parts.push(if end == start { start.to_string() } else { format!("{start}-{end}") });
        k += 1;
    }
    parts.join(",")
}

/// Estimated wall-time limit of one task, in seconds.
pub fn estimated_time(manifest: &Manifest, indices: &[usize]) -> u64 {
    let per_thread = manifest.spec.slurm.throughput.unwrap_or(DEFAULT_THROUGHPUT);
    let rate = per_thread * manifest.spec.threads as f64;
    let worst =
        indices.iter().map(|&i| manifest.points[i].estimated_particle_steps).fold(0.0, f64::max);
    ((TIME_FACTOR * worst / rate).ceil() as u64).max(MIN_TIME_SECS)
}

/// Write `DIR/slurm/array.sbatch` for the points not finished; returns its path and the
/// indices it covers (None if every point is finished).
pub fn write_script(
    dir: &Path,
    manifest: &Manifest,
    over: &SlurmOverrides,
    retry_failed: bool,
) -> Result<Option<(PathBuf, Vec<usize>)>> {
    let indices: Vec<usize> = manifest
        .points
        .iter()
        .zip(&manifest.states)
        .filter(|(_, s)| match s {
            PointState::Done | PointState::Running | PointState::Queued => false,
            PointState::Failed => retry_failed,
            _ => true,
        })
        .map(|(p, _)| p.index)
        .collect();
    if indices.is_empty() {
        return Ok(None);
    }
    let s = &manifest.spec.slurm;
    let time = match over.time.as_ref().or(s.time.as_ref()) {
        Some(t) => format_slurm_time(parse_slurm_time(t).ok_or_else(|| {
            UsageError(format!("--time {t:?}: expected [D-]HH:MM:SS, MM:SS or minutes"))
        })?),
        None => format_slurm_time(estimated_time(manifest, &indices)),
    };
    let dir = std::fs::canonicalize(dir).with_context(|| format!("resolving {}", dir.display()))?;
    let exe = std::env::current_exe().context("locating the arrest executable")?;
    let logs = dir.join("slurm").join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let mut array = array_list(&indices);
    if let Some(m) = over.max_running.or(s.max_running) {
        array.push_str(&format!("%{m}"));
    }
    let mut script = String::from("#!/bin/bash\n");
    script.push_str(&format!(
        "# arrest sweep {}: {} of {} points\n",
        manifest.spec.name,
        indices.len(),
        manifest.points.len()
    ));
    script.push_str(&format!("#SBATCH --job-name=arrest-{}\n", manifest.spec.name));
    script.push_str(&format!("#SBATCH --array={array}\n"));
    script.push_str(&format!("#SBATCH --time={time}\n"));
    script.push_str("#SBATCH --ntasks=1\n");
    script.push_str(&format!("#SBATCH --cpus-per-task={}\n", manifest.spec.threads));
    script.push_str(&format!("#SBATCH --output={}/%A_%a.out\n", logs.display()));
    if let Some(p) = over.partition.as_ref().or(s.partition.as_ref()) {
        script.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    if let Some(a) = over.account.as_ref().or(s.account.as_ref()) {
        script.push_str(&format!("#SBATCH --account={a}\n"));
    }
    script.push_str(&format!(
        "exec {:?} sweep --point \"$SLURM_ARRAY_TASK_ID\" {:?}\n",
        exe.display().to_string(),
        dir.display().to_string()
    ));
    let path = dir.join("slurm").join("array.sbatch");
    std::fs::write(&path, script).with_context(|| format!("writing {}", path.display()))?;
    Ok(Some((path, indices)))
}

/// Submit a script with `sbatch --parsable`; returns the job id.
pub fn submit(script: &Path) -> Result<String> {
    let out = Command::new("sbatch").arg("--parsable").arg(script).output().context(
        "running sbatch (is Slurm installed? scripts/slurm-local.sh up starts a one-node Slurm)",
    )?;
    if !out.status.success() {
        bail!(
            "sbatch {} failed: {}",
            script.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() {
        bail!("sbatch printed no job id");
    }
    Ok(id)
}

/// The queue states of the array tasks of `jobs` (index → queued or running), from
/// `squeue -r` (one line per array element). Empty if squeue is missing or fails.
pub fn queue_states(jobs: &[String]) -> BTreeMap<usize, PointState> {
    let mut states = BTreeMap::new();
    let Ok(out) =
        Command::new("squeue").args(["-h", "-r", "-o", "%i|%T", "-j", &jobs.join(",")]).output()
    else {
        return states;
    };
    if !out.status.success() {
        return states;
    }
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let Some((id, state)) = line.trim().split_once('|') else { continue };
        let Some((_, task)) = id.split_once('_') else { continue };
        let Ok(index) = task.parse::<usize>() else { continue };
        let s = match state {
            "RUNNING" | "COMPLETING" | "CONFIGURING" => PointState::Running,
            "PENDING" | "REQUEUED" | "SUSPENDED" => PointState::Queued,
            _ => continue,
        };
        states.insert(index, s);
    }
    states
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_lists_compress_runs() {
        assert_eq!(array_list(&[0, 1, 2, 3]), "0-3");
        assert_eq!(array_list(&[0, 2, 3, 4, 7]), "0,2-4,7");
        assert_eq!(array_list(&[5]), "5");
    }
}
