//! Running a sweep on this machine: `jobs` points at once, each a child process
//! `arrest sweep --point I DIR` (the same command a Slurm task runs) with its output in
//! `points/NAME/sweep.log`. Progress is read from the points' own files (the last accumulated
//! strain in `timeseries.csv` against the point's strain), so the display needs nothing from
//! the children: a bar per running point and one for the sweep on a terminal, a plain line every
//! few seconds otherwise.

use super::{Manifest, PointState, results, state_counts};
use crate::headless::progress::PLAIN_INTERVAL;
use anyhow::{Context, Result, bail};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::VecDeque;
use std::io::{IsTerminal, Read, Seek, SeekFrom};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// How often the children and their files are looked at.
const POLL: Duration = Duration::from_millis(250);

/// Options of a local sweep.
#[derive(Clone, Debug)]
pub struct LocalOptions {
    /// Points run at once.
    pub jobs: usize,
    /// No progress display.
    pub quiet: bool,
    /// Rerun points that failed before.
    pub retry_failed: bool,
}

struct Running {
    index: usize,
    child: Child,
    bar: ProgressBar,
    started: Instant,
}

/// The fraction of a point's strain done, from the last line of its `timeseries.csv`.
pub fn point_fraction(dir: &Path, strain: f64) -> Option<f64> {
    let path = dir.join("timeseries.csv");
    let mut f = std::fs::File::open(&path).ok()?;
    let mut header = String::new();
    std::io::BufRead::read_line(&mut std::io::BufReader::new(&mut f), &mut header).ok()?;
    let column = header.trim_end().split(',').position(|c| c == "accumulated_strain")?;
    let len = f.metadata().ok()?.len();
    f.seek(SeekFrom::Start(len.saturating_sub(4096))).ok()?;
    let mut tail = String::new();
    f.read_to_string(&mut tail).ok()?;
    let last = tail.lines().rev().find(|l| l.split(',').count() > column)?;
    let value: f64 = last.split(',').nth(column)?.parse().ok()?;
    Some((value / strain).clamp(0.0, 1.0))
}

/// Run every point of the sweep in `dir` that is not finished; then write `results.csv`.
/// Returns the final states.
pub fn run_local(dir: &Path, opts: &LocalOptions) -> Result<Vec<PointState>> {
    let mut manifest = Manifest::read(dir)?;
    manifest.refresh_states(dir);
    let exe = std::env::current_exe().context("locating the arrest executable")?;
    let mut queue: VecDeque<usize> = manifest
        .points
        .iter()
        .zip(&manifest.states)
        .filter(|(_, s)| match s {
            PointState::Done | PointState::Running | PointState::Queued => false,
            PointState::Failed => opts.retry_failed,
            _ => true,
        })
        .map(|(p, _)| p.index)
        .collect();
    let total: f64 = manifest.points.iter().map(|p| p.estimated_particle_steps).sum();
    let already: f64 = manifest
        .points
        .iter()
        .zip(&manifest.states)
        .filter(|(_, s)| **s == PointState::Done)
        .map(|(p, _)| p.estimated_particle_steps)
        .sum();
    let terminal = std::io::stderr().is_terminal() && !opts.quiet;
    let multi = MultiProgress::with_draw_target(if terminal {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    });
    let overall = multi.add(ProgressBar::new(1000));
    overall.set_style(
        ProgressStyle::with_template("{prefix:>12} [{bar:30}] {percent:>3}% {msg} ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    overall.set_prefix("sweep");
    let point_style = ProgressStyle::with_template("{prefix:>12} [{bar:30}] {percent:>3}% {msg}")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    if !opts.quiet {
        eprintln!(
            "sweep {}: {} points ({}), running {} with {} at once",
            manifest.spec.name,
            manifest.points.len(),
            state_counts(&manifest.states),
            queue.len(),
            opts.jobs
        );
    }
    let started = Instant::now();
    let mut last_plain = Instant::now();
    let mut running: Vec<Running> = Vec::new();
    let mut failures = Vec::new();
    loop {
        while running.len() < opts.jobs
            && let Some(index) = queue.pop_front()
        {
            let p = &manifest.points[index];
            let pdir = manifest.point_dir(dir, p);
            std::fs::create_dir_all(&pdir)?;
            let log = std::fs::File::create(pdir.join("sweep.log"))
                .with_context(|| format!("creating {}/sweep.log", pdir.display()))?;
            let child = Command::new(&exe)
                .arg("sweep")
                .arg("--point")
                .arg(index.to_string())
                .arg(dir)
                .stdin(Stdio::null())
                .stdout(log.try_clone()?)
                .stderr(log)
                .spawn()
                .with_context(|| format!("starting {}", exe.display()))?;
            let bar = multi.add(ProgressBar::new(1000));
            bar.set_style(point_style.clone());
            bar.set_prefix(format!("#{index}"));
            bar.set_message(p.name.clone());
            running.push(Running { index, child, bar, started: Instant::now() });
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(POLL);
        let mut k = 0;
        while k < running.len() {
            let r = &mut running[k];
            if let Some(status) = r.child.try_wait()? {
                let r = running.swap_remove(k);
                r.bar.finish_and_clear();
                let p = &manifest.points[r.index];
                let state = PointState::of_dir(&manifest.point_dir(dir, p));
                manifest.states[r.index] = state;
                if !status.success() || state != PointState::Done {
                    failures.push(r.index);
                    let msg = format!(
                        "point {} ({}) failed after {:.0} s: see {}",
                        r.index,
                        p.name,
                        r.started.elapsed().as_secs_f64(),
                        manifest.point_dir(dir, p).join("sweep.log").display()
                    );
                    if opts.quiet {
                        // The summary at the end says it.
                    } else if terminal {
                        multi.println(msg)?;
                    } else {
                        eprintln!("{msg}");
                    }
                }
                manifest.write(dir)?;
                continue;
            }
            k += 1;
        }
        // Progress: the finished work plus each running point's fraction.
        let mut done_work: f64 = manifest
            .points
            .iter()
            .zip(&manifest.states)
            .filter(|(_, s)| **s == PointState::Done)
            .map(|(p, _)| p.estimated_particle_steps)
            .sum();
        let mut lines = Vec::new();
        for r in &running {
            let p = &manifest.points[r.index];
            let f = point_fraction(&manifest.point_dir(dir, p), p.strain).unwrap_or(0.0);
            r.bar.set_position((f * 1000.0) as u64);
            done_work += f * p.estimated_particle_steps;
            lines.push(format!("#{} {:.0}%", r.index, 100.0 * f));
        }
        let fraction = if total > 0.0 { (done_work / total).clamp(0.0, 1.0) } else { 1.0 };
        overall.set_position((fraction * 1000.0) as u64);
        let finished = manifest.states.iter().filter(|s| **s == PointState::Done).count();
        overall.set_message(format!("{finished}/{} done", manifest.points.len()));
        if !terminal && !opts.quiet && last_plain.elapsed() >= PLAIN_INTERVAL {
            last_plain = Instant::now();
            let elapsed = started.elapsed().as_secs_f64();
            let new_work = done_work - already;
            let eta = if new_work > 0.0 && fraction < 1.0 {
                format!(", ETA {:.0} s", elapsed * (total - done_work) / new_work)
            } else {
                String::new()
            };
            eprintln!(
                "sweep: {:.0}% ({finished}/{} done; running {}) ({elapsed:.0} s{eta})",
                100.0 * fraction,
                manifest.points.len(),
                lines.join(", ")
            );
        }
    }
    overall.finish_and_clear();
    manifest.refresh_states(dir);
    manifest.write(dir)?;
    results::write(dir, &manifest)?;
    if !opts.quiet {
        eprintln!(
            "sweep {} in {:.0} s: {} — {}",
            manifest.spec.name,
            started.elapsed().as_secs_f64(),
            state_counts(&manifest.states),
            dir.join("results.csv").display()
        );
    }
    if !failures.is_empty() {
        failures.sort_unstable();
        bail!(
            "{} point(s) failed ({:?}); their errors are in points/*/point.json and sweep.log",
            failures.len(),
            failures
        );
    }
    Ok(manifest.states)
}

/// The default number of points at once: the cores over the threads per point.
pub fn default_jobs(threads_per_point: usize) -> usize {
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    (cores / threads_per_point.max(1)).max(1)
}
