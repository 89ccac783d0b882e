//! Deterministic data parallelism. Every pass computes each item (a pair, a particle) from
//! inputs that do not depend on how the items are split, so the split can follow the hardware:
//! the items are cut into one contiguous range per thread, each thread takes the same range in
//! every pass (a [`team`] of threads that stays awake between the passes of a step) and, when
//! done, the pieces of other ranges not yet taken; per-piece reports are combined in item
//! order. Results are bit-identical for any number of threads.
//! The number of threads is that of the rayon pool the caller runs in (`--threads`).
//!
//! Static ranges keep each thread on the same part of the (height-sorted) packing in every
//! pass, so the forces a thread writes in the pair pass are mostly gathered by the same thread
//! in the particle pass, from its own cache. With one thread, or too little work to be worth
//! waking the pool, the whole range runs in place.
//!
//! The uses of `unsafe` in the core: here, handing each thread a `&mut` to its own disjoint range
//! of a slice (the ranges never overlap, so no two threads alias an element), and in [`team`],
//! lending a pass's closure to the workers that joined it until they have finished it.
#![allow(unsafe_code)]

mod team;

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

/// Default of [`min_items_per_thread`]: below this many items per thread a pass runs on the
/// calling thread alone.
pub const MIN_ITEMS_PER_THREAD: usize = 256;

static MIN_ITEMS: AtomicUsize = AtomicUsize::new(MIN_ITEMS_PER_THREAD);

/// The smallest share of a pass worth a thread.
pub fn min_items_per_thread() -> usize {
    MIN_ITEMS.load(Ordering::Relaxed)
}

/// Change the smallest share of a pass worth a thread (tests lower it to 1 to exercise the
/// parallel split on small systems; results do not depend on it).
pub fn set_min_items_per_thread(n: usize) {
    MIN_ITEMS.store(n.max(1), Ordering::Relaxed);
}

/// A mutable slice shared across the threads of a pass, each of which takes a disjoint
/// range of it.
struct Shared<T>(*mut T, usize);

// Safety: each thread gets a disjoint subrange (see `range`), so no element is aliased.
unsafe impl<T: Send> Send for Shared<T> {}
unsafe impl<T: Send> Sync for Shared<T> {}

impl<T> Shared<T> {
    fn new(s: &mut [T]) -> Self {
        Shared(s.as_mut_ptr(), s.len())
    }

    /// The subslice [lo, hi).
    ///
    /// # Safety
    /// Callers must hand out disjoint ranges only, while the original borrow is alive.
    #[allow(clippy::mut_from_ref)]
    unsafe fn range(&self, lo: usize, hi: usize) -> &mut [T] {
        debug_assert!(lo <= hi && hi <= self.1);
        unsafe { std::slice::from_raw_parts_mut(self.0.add(lo), hi - lo) }
    }
}

/// The threads a pass may use: the rayon pool's (`--threads`), but no more than the processors
/// this process may run on (affinity, cgroup quota). A team's threads wait by spinning, so more
/// of them than processors would wait for each other: `--threads 4` on two cores ran 1.3 M
/// particle-steps/s against 8.4 M at two (docs/BENCHMARKS.md, "Issue 13, eleventh step").
fn team_size() -> usize {
    use std::sync::OnceLock;
    static PROCESSORS: OnceLock<usize> = OnceLock::new();
    if OVERSUBSCRIBE.load(Ordering::Relaxed) {
        return rayon::current_num_threads();
    }
    let processors =
        *PROCESSORS.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    rayon::current_num_threads().min(processors)
}

static OVERSUBSCRIBE: AtomicBool = AtomicBool::new(false);

/// Let passes use all of the rayon pool's threads even beyond the processors (tests set it to
/// exercise more ranges than the machine has cores; results do not depend on it).
pub fn set_oversubscription(allowed: bool) {
    OVERSUBSCRIBE.store(allowed, Ordering::Relaxed);
}

/// Pieces of each thread's range of a pass: the units another thread can take over.
const CHUNKS: usize = 4;

/// How many of a team of `size` threads a pass of `len` items is cut for.
fn threads_for(len: usize, size: usize) -> usize {
    let min = min_items_per_thread();
    if size <= 1 || len < 2 * min { 1 } else { size.min(len / min) }
}

/// Run `body(lo, hi)` over the pieces [lo, hi) of `len` items, on this thread's team, and reduce
/// the reports in item order.
fn split<R, F, G>(len: usize, body: F, reduce: G) -> Option<R>
where
    R: Send,
    F: Fn(usize, usize) -> R + Sync,
    G: Fn(R, R) -> R,
{
    let size = team_size();
    let threads = threads_for(len, size);
    if threads == 1 {
        return (len > 0).then(|| body(0, len));
    }
    team::with_team(size, |team| {
        let Some(team) = team else {
            // Inside a pass, or the process's shared team is busy: all of it here (every
            // item's result is the same however the items are cut).
            return Some(body(0, len));
        };
        // The pieces' counters and results: on the stack for teams up to STACK_TEAM threads
        // (no allocation per pass), else on the heap.
        let next = Slots::<_, STACK_TEAM>::new(threads, |t| AtomicUsize::new(t * CHUNKS));
        let results =
            Slots::<_, { STACK_TEAM * CHUNKS }>::new(threads * CHUNKS, |_| Mutex::new(None));
        run_pieces(team, len, &next, &results, &body, reduce)
    })
}

/// Teams up to this size keep a pass's bookkeeping on the stack.
const STACK_TEAM: usize = 8;

/// `len` values made by `f(index)`: in an array of `N` on the stack when they fit (its spare
/// entries made too, and never read), else in a vector.
enum Slots<T, const N: usize> {
    Stack([T; N], usize),
    Heap(Vec<T>),
}

impl<T, const N: usize> Slots<T, N> {
    fn new(len: usize, f: impl FnMut(usize) -> T) -> Self {
        if len <= N {
            Slots::Stack(std::array::from_fn(f), len)
        } else {
            Slots::Heap((0..len).map(f).collect())
        }
    }
}

impl<T, const N: usize> std::ops::Deref for Slots<T, N> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        match self {
            Slots::Stack(values, len) => &values[..*len],
            Slots::Heap(values) => values,
        }
    }
}

/// One pass of `len` items on `team`, cut into `results.len()` pieces, `CHUNKS` per thread, with
/// `next[t]` the next piece of thread t's range (starting at t × CHUNKS).
fn run_pieces<R, F, G>(
    team: &mut team::Team,
    len: usize,
    next: &[AtomicUsize],
    results: &[Mutex<Option<R>>],
    body: &F,
    reduce: G,
) -> Option<R>
where
    R: Send,
    F: Fn(usize, usize) -> R + Sync,
    G: Fn(R, R) -> R,
{
    let threads = next.len();
    let chunks = results.len();
    // Thread t's range in CHUNKS pieces; each thread does its own range's pieces first (the
    // same items in every pass), then any piece another thread has not taken (one the system is
    // not running, or slow), so no thread waits for one that does not come.
    team.run(&|t| {
        for owner in (0..threads).map(|k| (t + k) % threads) {
            loop {
                let c = next[owner].fetch_add(1, Ordering::Relaxed);
                if c >= (owner + 1) * CHUNKS {
                    break;
                }
                let r = body(c * len / chunks, (c + 1) * len / chunks);
                *results[c].lock().unwrap_or_else(PoisonError::into_inner) = Some(r);
            }
        }
    });
    results
        .iter()
        .filter_map(|r| r.lock().unwrap_or_else(PoisonError::into_inner).take())
        .reduce(reduce)
}

/// Process `data` by contiguous ranges; `f(base, range)` gets the index of the range's first item.
/// Reports are reduced with `reduce` (associative and commutative).
pub fn map_reduce<T, R, F, G>(data: &mut [T], f: F, reduce: G) -> Option<R>
where
    T: Send,
    R: Send,
    F: Fn(usize, &mut [T]) -> R + Sync,
    G: Fn(R, R) -> R,
{
    let len = data.len();
    let a = Shared::new(data);
    // Safety: `split` gives each call a disjoint [lo, hi).
    split(len, |lo, hi| f(lo, unsafe { a.range(lo, hi) }), reduce)
}

/// The same over four slices of equal length, split alike; the fourth may be empty, and each
/// range then gets an empty slice of it.
pub fn map_reduce4<A, B, C, D, R, F, G>(
    a: &mut [A],
    b: &mut [B],
    c: &mut [C],
    d: &mut [D],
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
    G: Fn(R, R) -> R,
{
    let len = a.len();
    let d_empty = d.is_empty();
    assert!(
        b.len() == len && c.len() == len && (d_empty || d.len() == len),
        "slices of different lengths"
    );
    let (a, b, c, d) = (Shared::new(a), Shared::new(b), Shared::new(c), Shared::new(d));
    // Safety: disjoint ranges of four distinct slices.
    split(
        len,
        |lo, hi| unsafe {
            let d = if d_empty { &mut [] } else { d.range(lo, hi) };
            f(lo, a.range(lo, hi), b.range(lo, hi), c.range(lo, hi), d)
        },
        reduce,
    )
}

/// Process `data` by ranges, without a report.
pub fn for_each<T, F>(data: &mut [T], f: F)
where
    T: Send,
    F: Fn(usize, &mut [T]) + Sync,
{
    map_reduce(data, |base, d| f(base, d), |_, _| ());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_hold_exactly_len_values_on_the_stack_or_the_heap() {
        let stack = Slots::<usize, 4>::new(3, |i| 10 * i);
        assert!(matches!(stack, Slots::Stack(..)));
        assert_eq!(&*stack, &[0, 10, 20]);
        let heap = Slots::<usize, 4>::new(6, |i| 10 * i);
        assert!(matches!(heap, Slots::Heap(..)));
        assert_eq!(&*heap, &[0, 10, 20, 30, 40, 50]);
        assert!(Slots::<usize, 4>::new(0, |i| i).is_empty());
    }

    #[test]
    fn map_reduce4_hands_an_empty_fourth_slice_to_every_range() {
        set_oversubscription(true);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        let (mut a, mut b, mut c) = (vec![0u32; 4097], vec![0u32; 4097], vec![0u32; 4097]);
        let mut d: Vec<u32> = Vec::new();
        let (items, ranges) = pool.install(|| {
            map_reduce4(
                &mut a,
                &mut b,
                &mut c,
                &mut d,
                |base, a, b, c, d| {
                    assert!(d.is_empty() && a.len() == b.len() && b.len() == c.len());
                    for (k, x) in a.iter_mut().enumerate() {
                        *x = (base + k) as u32;
                    }
                    (a.len(), 1)
                },
                |x, y| (x.0 + y.0, x.1 + y.1),
            )
            .unwrap()
        });
        assert_eq!(items, 4097);
        assert!(ranges > 1, "split into {ranges} ranges");
        assert!(a.iter().enumerate().all(|(k, &x)| x == k as u32));
    }

    #[test]
    fn ranges_cover_every_item_once_for_any_thread_count() {
        set_oversubscription(true);
        // 9 and 12: teams beyond STACK_TEAM keep their bookkeeping on the heap.
        for threads in [1, 2, 3, 4, 9, 12] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            for len in [0, 1, 255, 512, 1000, 4097] {
                let mut v = vec![0u32; len];
                let total = pool.install(|| {
                    map_reduce(
                        &mut v,
                        |base, s| {
                            for (k, x) in s.iter_mut().enumerate() {
                                *x += (base + k) as u32 + 1;
                            }
                            s.len()
                        },
                        |a, b| a + b,
                    )
                });
                assert_eq!(total.unwrap_or(0), len);
                assert!(v.iter().enumerate().all(|(k, &x)| x == k as u32 + 1));
            }
        }
    }
}
