//! Deterministic data parallelism: work is split into fixed-size chunks (independent of the
//! thread count), each chunk is processed by the same code serially or on rayon's pool, and
//! per-chunk reports are combined with order-independent reductions (max, or, integer sums).
//! Results are therefore bit-identical for any number of threads.
//!
//! With one thread in the current pool the chunks run in a plain loop, avoiding rayon's
//! scheduling overhead.

use rayon::prelude::*;

/// Run serially when there is one thread, or fewer than four chunks of work (small systems:
/// waking the pool would cost more than the work).
fn serial(len: usize, chunk: usize) -> bool {
    rayon::current_num_threads() == 1 || len < 4 * chunk
}

/// Process `data` in chunks of `chunk` items; `f(base, chunk)` gets the index of the chunk's first
/// item. The chunk reports are reduced with `reduce` (which must be associative and commutative).
pub fn map_reduce_chunks<T, R, F, G>(data: &mut [T], chunk: usize, f: F, reduce: G) -> Option<R>
where
    T: Send,
    R: Send,
    F: Fn(usize, &mut [T]) -> R + Sync,
    G: Fn(R, R) -> R + Sync,
{
    if serial(data.len(), chunk) {
        data.chunks_mut(chunk).enumerate().map(|(c, d)| f(c * chunk, d)).reduce(&reduce)
    } else {
        data.par_chunks_mut(chunk).enumerate().map(|(c, d)| f(c * chunk, d)).reduce_with(&reduce)
    }
}

/// The same over three slices of equal length, chunked alike.
pub fn map_reduce_chunks3<A, B, C, R, F, G>(
    a: &mut [A],
    b: &mut [B],
    c: &mut [C],
    chunk: usize,
    f: F,
    reduce: G,
) -> Option<R>
where
    A: Send,
    B: Send,
    C: Send,
    R: Send,
    F: Fn(usize, &mut [A], &mut [B], &mut [C]) -> R + Sync,
    G: Fn(R, R) -> R + Sync,
{
    debug_assert!(a.len() == b.len() && b.len() == c.len());
    if serial(a.len(), chunk) {
        a.chunks_mut(chunk)
            .zip(b.chunks_mut(chunk))
            .zip(c.chunks_mut(chunk))
            .enumerate()
            .map(|(k, ((a, b), c))| f(k * chunk, a, b, c))
            .reduce(&reduce)
    } else {
        a.par_chunks_mut(chunk)
            .zip(b.par_chunks_mut(chunk))
            .zip(c.par_chunks_mut(chunk))
            .enumerate()
            .map(|(k, ((a, b), c))| f(k * chunk, a, b, c))
            .reduce_with(&reduce)
    }
}

/// The same over four slices of equal length, chunked alike.
#[allow(clippy::too_many_arguments)]
pub fn map_reduce_chunks4<A, B, C, D, R, F, G>(
    a: &mut [A],
    b: &mut [B],
    c: &mut [C],
    d: &mut [D],
    chunk: usize,
    f: F,
    reduce: G,
) -> Option<R>
where
    A: Send,
    B: Send,
    C: Send,
    D: Send,
    R: Send,
    F: Fn(usize, &mut [A], &mut [B], &mut [C], &mut [D]) -> R + Sync,
    G: Fn(R, R) -> R + Sync,
{
    debug_assert!(a.len() == b.len() && b.len() == c.len() && c.len() == d.len());
    if serial(a.len(), chunk) {
        a.chunks_mut(chunk)
            .zip(b.chunks_mut(chunk))
            .zip(c.chunks_mut(chunk))
            .zip(d.chunks_mut(chunk))
            .enumerate()
            .map(|(k, (((a, b), c), d))| f(k * chunk, a, b, c, d))
            .reduce(&reduce)
    } else {
        a.par_chunks_mut(chunk)
            .zip(b.par_chunks_mut(chunk))
            .zip(c.par_chunks_mut(chunk))
            .zip(d.par_chunks_mut(chunk))
            .enumerate()
            .map(|(k, (((a, b), c), d))| f(k * chunk, a, b, c, d))
            .reduce_with(&reduce)
    }
}

/// Process `data` in chunks, without a report.
pub fn for_each_chunk<T, F>(data: &mut [T], chunk: usize, f: F)
where
    T: Send,
    F: Fn(usize, &mut [T]) + Sync,
{
    map_reduce_chunks(data, chunk, |base, d| f(base, d), |_, _| ());
}
