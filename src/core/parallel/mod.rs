//! Deterministic data parallelism. Every pass computes each item (a pair, a particle) from
//! inputs that do not depend on how the items are split, so the split can follow the hardware:
//! the items are cut into one contiguous range per thread, each thread takes the same range in
//! every pass (a [`team`] of threads that stays awake between the passes of a step), in pieces
//! that shrink towards its end, and when done helps the ranges not finished, from their other
//! end ([`run_claims`]); each thread combines its pieces' reports, and the threads' reports are
//! combined by an associative and commutative reduction (sums of counts, maxima, "or"), so the
//! result does not depend on how the pieces fell. Results are bit-identical for any number of
//! threads.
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

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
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

/// How many of a team of `size` threads a pass of `len` items is cut for.
fn threads_for(len: usize, size: usize) -> usize {
    let min = min_items_per_thread();
    if size <= 1 || len < 2 * min { 1 } else { size.min(len / min) }
}

/// Run `body(lo, hi)` over the pieces [lo, hi) of `len` items, on this thread's team, and reduce
/// the reports (an associative and commutative `reduce`).
fn split<R, F, G>(len: usize, body: F, reduce: G) -> Option<R>
where
    R: Send,
    F: Fn(usize, usize) -> R + Sync,
    G: Fn(R, R) -> R + Sync,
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
        // Each range's unclaimed items and each member's report: on the stack for teams up to
        // STACK_TEAM threads (no allocation per pass), else on the heap.
        assert!(u32::try_from(len).is_ok(), "a pass of {len} items: more than a range can count");
        let ranges = Slots::<_, STACK_TEAM>::new(threads, |t| {
            let (lo, hi) = range_of(t, len, threads);
            CacheLine(AtomicU64::new(pack(0, hi - lo)))
        });
        // One per member of the team: members beyond `threads` only help.
        let results = Slots::<_, STACK_TEAM>::new(size, |_| CacheLine(Mutex::new(None)));
        run_claims(team, len, &ranges, &results, &body, reduce)
    })
}

/// Thread t's range [lo, hi) of `len` items cut into `threads` ranges.
fn range_of(t: usize, len: usize, threads: usize) -> (usize, usize) {
    (t * len / threads, (t + 1) * len / threads)
}

/// A value alone in its cache line (and the adjacent one, which Zen and Intel cores prefetch in
/// pairs): written by one thread and read by another, a shared line would move at every write.
#[repr(align(128))]
struct CacheLine<T>(T);

/// The front and back of a range's unclaimed items (offsets in the range), in one word, so that
/// its owner and a helper claim from the two ends with one compare-and-swap.
fn pack(front: usize, back: usize) -> u64 {
    debug_assert!(front <= back && back <= u32::MAX as usize);
    ((front as u64) << 32) | back as u64
}

/// [`pack`]'s front and back.
fn unpack(v: u64) -> (usize, usize) {
    ((v >> 32) as usize, (v & 0xffff_ffff) as usize)
}

/// The smallest piece claimed (items), unless an eighth of the range is larger; a range's last
/// piece may be shorter. So a range goes in four or five pieces (a half, a quarter, eighths),
/// each costing a claim and a call; more and smaller pieces measured slower (docs/BENCHMARKS.md,
/// "Issue 13, eighteenth step").
const MIN_PIECE: usize = 64;

/// One pass of `len` items on `team`, `ranges.len()` ranges: each thread claims pieces of its
/// own range from the front, half of what is left each time down to an eighth of the range (so
/// its pieces shrink towards the end, where a wait for the slowest would start), then helps the
/// other ranges from their back, a quarter of what is left each time (large pieces when a range
/// is far behind, small ones near its end). Each thread reduces its own pieces' reports and
/// stores one; those are reduced in thread order. The reduction is associative and commutative,
/// so the result is the same however the pieces fell.
fn run_claims<R, F, G>(
    team: &mut team::Team,
    len: usize,
    ranges: &[CacheLine<AtomicU64>],
    results: &[CacheLine<Mutex<Option<R>>>],
    body: &F,
    reduce: G,
) -> Option<R>
where
    R: Send,
    F: Fn(usize, usize) -> R + Sync,
    G: Fn(R, R) -> R + Sync,
{
    let threads = ranges.len();
    team.run(&|t| {
        let mut acc: Option<R> = None;
        for owner in (0..threads).map(|k| (t + k) % threads) {
            let (base, end) = range_of(owner, len, threads);
            let state = &ranges[owner].0;
            let own = owner == t;
            let min = MIN_PIECE.max((end - base) / 8);
            let mut v = state.load(Ordering::Relaxed);
            loop {
                let (f, b) = unpack(v);
                if f >= b {
                    break;
                }
                let rem = b - f;
                let (lo, hi, next) = if own {
                    let s = (rem / 2).max(min).min(rem);
                    (f, f + s, pack(f + s, b))
                } else {
                    let s = (rem / 4).max(min).min(rem);
                    (b - s, b, pack(f, b - s))
                };
                match state.compare_exchange_weak(v, next, Ordering::Relaxed, Ordering::Relaxed) {
                    Ok(_) => {
                        let r = body(base + lo, base + hi);
                        acc = Some(match acc.take() {
                            Some(a) => reduce(a, r),
                            None => r,
                        });
                        v = state.load(Ordering::Relaxed);
                    }
                    Err(now) => v = now,
                }
            }
        }
        if let Some(a) = acc {
            *results[t].0.lock().unwrap_or_else(PoisonError::into_inner) = Some(a);
        }
    });
    results
        .iter()
        .filter_map(|r| r.0.lock().unwrap_or_else(PoisonError::into_inner).take())
        .reduce(&reduce)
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

/// Process `data` by contiguous ranges; `f(base, range)` gets the index of the range's first item.
/// Reports are reduced with `reduce` (associative and commutative).
pub fn map_reduce<T, R, F, G>(data: &mut [T], f: F, reduce: G) -> Option<R>
where
    T: Send,
    R: Send,
    F: Fn(usize, &mut [T]) -> R + Sync,
    G: Fn(R, R) -> R + Sync,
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
    G: Fn(R, R) -> R + Sync,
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
    fn a_slow_range_is_helped_from_its_back_and_every_item_runs_once() {
        set_oversubscription(true);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let pieces = Mutex::new(Vec::new());
        let helped = AtomicBool::new(false);
        let mut v = vec![0u32; 4096];
        pool.install(|| {
            map_reduce(
                &mut v,
                |base, s| {
                    // The first range's owner is slow: its first piece waits (up to 10 s) until
                    // the other thread, done with its own range, has taken the first range's
                    // last piece.
                    if base == 0 {
                        let start = std::time::Instant::now();
                        while !helped.load(Ordering::Acquire) && start.elapsed().as_secs() < 10 {
                            std::thread::sleep(std::time::Duration::from_millis(1));
                        }
                    } else if base < 2048 {
                        helped.store(true, Ordering::Release);
                    }
                    s.iter_mut().for_each(|x| *x += 1);
                    let thread = std::thread::current().id();
                    pieces.lock().unwrap().push((base, base + s.len(), thread));
                },
                |_, _| (),
            )
        });
        assert!(v.iter().all(|&x| x == 1), "every item once");
        let in_order = pieces.into_inner().unwrap();
        // The owner's first claim is half its range; the helper's first piece of it, a quarter
        // of the rest taken from the back (at least an eighth of the range).
        let owner = in_order.iter().find(|p| p.0 == 0).map(|p| p.2);
        assert!(in_order.iter().any(|p| (p.0, p.1) == (0, 1024)), "{in_order:?}");
        let helped_first = in_order.iter().find(|p| p.0 < 2048 && Some(p.2) != owner);
        assert_eq!(helped_first.map(|p| (p.0, p.1)), Some((1792, 2048)), "{in_order:?}");
        let mut pieces: Vec<(usize, usize)> = in_order.iter().map(|p| (p.0, p.1)).collect();
        pieces.sort();
        assert!(pieces.windows(2).all(|w| w[0].1 == w[1].0), "{pieces:?}");
        assert_eq!(pieces.first().map(|p| p.0), Some(0));
        assert_eq!(pieces.last().map(|p| p.1), Some(4096));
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
