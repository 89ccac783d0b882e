//! The run driver shared by `arrest run` and the viewer, between the scenes below and the
//! outputs above: the sampler ([`sampler`]: schedule, measurements, cycles, observers), one row
//! type per output table ([`rows`]), the caption data of frames ([`frames`]) and the thread pool
//! a run steps on ([`with_pool`]).
//! `arrest run` is the driver plus table, checkpoint and output observers; the viewer's worker
//! is the driver plus a history observer.

pub mod frames;
pub mod rows;
pub mod sampler;

pub use frames::{fidelity_note, frame_info};
pub use sampler::{CycleRecord, Observer, Sampler, SamplerPosition};

/// Run `f` on a rayon pool with `threads` threads (all cores if None). The trajectory does not
/// depend on the count (docs/MODEL-NOTES.md, "Deterministic reduction").
pub fn with_pool<T: Send>(
    threads: Option<usize>,
    f: impl FnOnce() -> T + Send,
) -> anyhow::Result<T> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        anyhow::ensure!(t >= 1, "--threads must be at least 1");
        builder = builder.num_threads(t);
    }
    let pool = builder.build()?;
    Ok(pool.install(f))
}
