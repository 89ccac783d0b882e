//! Headless commands at the edge of the program: the run (and, built on it, the demo, the
//! accuracy study). They compose the core, the measurements, the scene presets and the outputs.

pub mod accuracy;
#[cfg(feature = "render")]
pub mod demo;
pub mod outputs;
pub mod progress;
pub mod run;
pub mod summary;

/// Run `f` on a rayon pool with `threads` threads (all cores if None).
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
