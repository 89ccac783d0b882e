//! The threads that run the passes of a step: a team of `size − 1` workers beside the calling
//! thread, which each take the same range in every pass ([`Team::run`]) and stay awake between
//! passes.
//!
//! Why not `rayon::broadcast`: a step is five short passes (tens of µs at N = 1000) separated by
//! short serial parts, and rayon's idle workers fall asleep within a few dozen `yield`s. On a
//! virtual machine waking a sleeping vCPU costs tens of µs (measured on the 2-vCPU Firecracker
//! host of docs/BENCHMARKS.md: 55–150 µs per pass with a 20 µs serial gap, against 3–17 µs for
//! this team), which made two threads 2.5× slower than one. Here a worker spins (`PAUSE`) for
//! [`SPINS`] rounds, then yields until [`PARK_AFTER`] has passed without a pass, and only then
//! parks on a condition variable: while a run steps, the workers never sleep; when it stops
//! (a paused viewer, the end of a run) they park and cost nothing.
//!
//! The calling thread publishes the pass as a borrowed closure, runs range 0 itself and waits
//! for the workers before it returns (also when its own range panics), so the closure outlives
//! every use. A worker's panic is caught and resumed on the calling thread.
#![allow(unsafe_code)]

use std::any::Any;
use std::cell::UnsafeCell;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Busy-wait rounds (`spin_loop`, ≈ 10–50 ns each) before a waiting thread starts yielding.
pub const SPINS: u32 = 2048;
/// How long a worker waits for the next pass before it parks: longer than any serial part of a
/// step, short enough that an idle run costs no processor time to speak of.
pub const PARK_AFTER: Duration = Duration::from_millis(2);

/// A pass: called with the thread's index in the team, 0 for the calling thread (`'static`
/// only as the workers' erased copy, see [`Team::run`]).
type Job = dyn Fn(usize) + Sync + 'static;

struct Shared {
    /// Incremented to start a pass (and to stop).
    epoch: AtomicU64,
    stop: AtomicBool,
    /// Workers still running the current pass.
    pending: AtomicUsize,
    /// The current pass; written by the calling thread only while no worker runs one (before
    /// the epoch's release increment, after `pending` reached 0).
    job: UnsafeCell<Option<*const Job>>,
    /// Workers parked (or about to) on `wake`.
    sleepers: AtomicUsize,
    lock: Mutex<()>,
    wake: Condvar,
    /// The first panic of a worker in the current pass.
    panic: Mutex<Option<Box<dyn Any + Send>>>,
}

// SAFETY: `job` is written only between passes (see the field) and read by workers after the
// epoch's acquire load that follows the write; the closure it points to is `Sync`.
unsafe impl Sync for Shared {}
unsafe impl Send for Shared {}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A team of threads that runs passes with a fixed assignment of ranges to threads.
pub struct Team {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
}

impl Team {
    /// The calling thread and up to `size − 1` workers (fewer if the system refuses threads: the
    /// results do not depend on the count).
    pub fn new(size: usize) -> Team {
        let shared = Arc::new(Shared {
            epoch: AtomicU64::new(0),
            stop: AtomicBool::new(false),
            pending: AtomicUsize::new(0),
            job: UnsafeCell::new(None),
            sleepers: AtomicUsize::new(0),
            lock: Mutex::new(()),
            wake: Condvar::new(),
            panic: Mutex::new(None),
        });
        let mut workers = Vec::with_capacity(size.saturating_sub(1));
        for index in 1..size {
            let s = Arc::clone(&shared);
            let spawned = std::thread::Builder::new()
                .name(format!("arrest-pass-{index}"))
                .spawn(move || work(&s, index));
            match spawned {
                Ok(handle) => workers.push(handle),
                Err(_) => break,
            }
        }
        Team { shared, workers }
    }

    /// Threads in the team, the calling one included.
    pub fn size(&self) -> usize {
        self.workers.len() + 1
    }

    /// Run `job(t)` for every t in 0..size(), t = 0 on the calling thread, and return when all
    /// have finished. A panic in any of them is resumed here.
    pub fn run(&self, job: &(dyn Fn(usize) + Sync)) {
        let s = &*self.shared;
        // SAFETY: the lifetime is erased for the workers' copy of the pointer; this function
        // does not return (nor unwind, see `Joined`) before every worker has finished with it.
        let erased: *const Job =
            unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync), &'static Job>(job) };
        // SAFETY: no worker runs a pass now (`pending` is 0), so none reads `job`.
        unsafe { *s.job.get() = Some(erased) };
        s.pending.store(self.workers.len(), Ordering::Relaxed);
        s.epoch.fetch_add(1, Ordering::SeqCst);
        wake_sleepers(s);
        {
            let _joined = Joined(s);
            job(0);
        }
        if let Some(p) = lock(&s.panic).take() {
            resume_unwind(p);
        }
    }
}

/// Waits, when dropped, until the workers have finished the current pass.
struct Joined<'a>(&'a Shared);

impl Drop for Joined<'_> {
    fn drop(&mut self) {
        let mut spins = 0_u32;
        while self.0.pending.load(Ordering::Acquire) != 0 {
            spins = spins.saturating_add(1);
            if spins < SPINS {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
    }
}

/// Wake parked workers, if any. SeqCst on both sides: either the worker's `sleepers` increment
/// is seen here (then it is waiting under the lock, and the notification reaches it), or it
/// comes after the epoch's increment, which its wait condition then sees.
fn wake_sleepers(s: &Shared) {
    if s.sleepers.load(Ordering::SeqCst) > 0 {
        let _guard = lock(&s.lock);
        s.wake.notify_all();
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        let s = &*self.shared;
        s.stop.store(true, Ordering::SeqCst);
        s.epoch.fetch_add(1, Ordering::SeqCst);
        wake_sleepers(s);
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

/// A worker: wait for each pass, run it, report it done.
fn work(s: &Shared, index: usize) {
    IN_TEAM.with(|t| t.set(true));
    let mut seen = 0;
    loop {
        seen = next_epoch(s, seen);
        if s.stop.load(Ordering::SeqCst) {
            return;
        }
        // SAFETY: written before the epoch this thread acquired; the closure lives until
        // `pending` reaches 0, which this thread's decrement below precedes.
        if let Some(job) = unsafe { *s.job.get() } {
            let job = unsafe { &*job };
            if let Err(p) = catch_unwind(AssertUnwindSafe(|| job(index))) {
                lock(&s.panic).get_or_insert(p);
            }
        }
        s.pending.fetch_sub(1, Ordering::Release);
    }
}

/// The epoch after `seen`: spinning, then yielding, then parked.
fn next_epoch(s: &Shared, seen: u64) -> u64 {
    let start = Instant::now();
    let mut spins = 0_u32;
    loop {
        let e = s.epoch.load(Ordering::Acquire);
        if e != seen {
            return e;
        }
        if spins < SPINS {
            spins += 1;
            std::hint::spin_loop();
        } else if start.elapsed() < PARK_AFTER {
            std::thread::yield_now();
        } else {
            let guard = lock(&s.lock);
            s.sleepers.fetch_add(1, Ordering::SeqCst);
            let guard = s
                .wake
                .wait_while(guard, |_| s.epoch.load(Ordering::SeqCst) == seen)
                .unwrap_or_else(PoisonError::into_inner);
            s.sleepers.fetch_sub(1, Ordering::SeqCst);
            drop(guard);
        }
    }
}

thread_local! {
    /// Whether this thread is a team's worker (a pass inside a pass runs serially).
    static IN_TEAM: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    /// The team of passes started from this thread.
    static TEAM: std::cell::RefCell<Option<Team>> = const { std::cell::RefCell::new(None) };
}

/// The team of callers outside any rayon pool (tests that step a system directly, several at
/// once): one for the process, so that concurrent callers do not each start `size − 1` spinning
/// threads; a caller that finds it busy runs serially (the results are the same).
static OUTSIDE_POOLS: Mutex<Option<Team>> = Mutex::new(None);

/// Run `f` with a team of `size` threads, or with `None` where the caller runs serially: inside
/// a pass (a worker, or the calling thread's own range), or when the process's team for callers
/// outside a pool is busy. A thread of a rayon pool (a run inside
/// [`with_pool`](crate::driver::with_pool)) has its own team, made on first use and remade for
/// another size.
pub fn with_team<T>(size: usize, f: impl FnOnce(Option<&Team>) -> T) -> T {
    if IN_TEAM.with(|t| t.get()) {
        return f(None);
    }
    if rayon::current_thread_index().is_none() {
        return match OUTSIDE_POOLS.try_lock() {
            Ok(mut slot) => f(Some(sized(&mut slot, size))),
            Err(std::sync::TryLockError::Poisoned(e)) => f(Some(sized(&mut e.into_inner(), size))),
            Err(std::sync::TryLockError::WouldBlock) => f(None),
        };
    }
    TEAM.with(|cell| match cell.try_borrow_mut() {
        Ok(mut slot) => f(Some(sized(&mut slot, size))),
        Err(_) => f(None),
    })
}

/// The team in `slot`, made or remade with `size` threads.
fn sized(slot: &mut Option<Team>, size: usize) -> &Team {
    if slot.as_ref().is_none_or(|t| t.size() != size) {
        *slot = None;
    }
    slot.get_or_insert_with(|| Team::new(size))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicU64, AtomicUsize};

    #[test]
    fn every_thread_runs_every_pass_once() {
        let team = Team::new(3);
        assert_eq!(team.size(), 3);
        let counts: Vec<AtomicUsize> = (0..3).map(|_| AtomicUsize::new(0)).collect();
        for _ in 0..1000 {
            team.run(&|t| {
                counts[t].fetch_add(1, Ordering::Relaxed);
            });
        }
        assert!(counts.iter().all(|c| c.load(Ordering::Relaxed) == 1000));
    }

    #[test]
    fn parked_workers_wake_for_the_next_pass() {
        let team = Team::new(2);
        let hits = AtomicUsize::new(0);
        for _ in 0..3 {
            team.run(&|_| {
                hits.fetch_add(1, Ordering::Relaxed);
            });
            // Parks after PARK_AFTER; a loaded machine may take longer to schedule it.
            let deadline = Instant::now() + Duration::from_secs(5);
            while team.shared.sleepers.load(Ordering::SeqCst) == 0 && Instant::now() < deadline {
                std::thread::sleep(PARK_AFTER);
            }
            assert_eq!(team.shared.sleepers.load(Ordering::SeqCst), 1, "the worker parked");
        }
        assert_eq!(hits.load(Ordering::Relaxed), 6);
    }

    #[test]
    fn a_workers_panic_reaches_the_caller_and_the_team_goes_on() {
        let team = Team::new(2);
        let r = catch_unwind(AssertUnwindSafe(|| {
            team.run(&|t| {
                if t == 1 {
                    panic!("in the worker");
                }
            })
        }));
        let msg = r.expect_err("the panic is resumed").downcast::<&str>().map(|m| *m);
        assert_eq!(msg.ok(), Some("in the worker"));
        let hits = AtomicUsize::new(0);
        team.run(&|_| {
            hits.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(hits.load(Ordering::Relaxed), 2);
    }

    #[test]
    fn a_pass_inside_a_pass_runs_serially() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("a pool");
        pool.install(|| {
            with_team(2, |team| {
                let team = team.expect("a pool thread's own team");
                assert_eq!(team.size(), 2);
                let inner = AtomicUsize::new(0);
                team.run(&|_| {
                    with_team(2, |t| {
                        assert!(t.is_none());
                        inner.fetch_add(1, Ordering::Relaxed);
                    });
                });
                assert_eq!(inner.load(Ordering::Relaxed), 2);
            })
        });
    }

    /// A measurement, not a check (docs/BENCHMARKS.md, "Issue 13, eleventh step"): µs per pass
    /// of a two-thread team and of `rayon::broadcast` over 1000 items, back to back and with
    /// 20 µs of serial work between passes. `cargo test --release --lib -- --ignored
    /// pass_cost --nocapture`.
    #[test]
    #[ignore]
    fn pass_cost_of_the_team_and_of_rayon_broadcast() {
        const ITEMS: usize = 1000;
        const PASSES: u32 = 20_000;
        let data: Vec<AtomicU64> = (0..ITEMS as u64).map(AtomicU64::new).collect();
        let work = |lo: usize, hi: usize| {
            for x in &data[lo..hi] {
                let v = f64::from_bits(x.load(Ordering::Relaxed)).mul_add(1.0, 0.5).sqrt();
                x.store(v.to_bits(), Ordering::Relaxed);
            }
        };
        let gap = |serial: Duration| {
            let t = Instant::now();
            while t.elapsed() < serial {
                std::hint::spin_loop();
            }
        };
        let per_pass = |run: &dyn Fn(), serial: Duration| {
            let t = Instant::now();
            for _ in 0..PASSES {
                run();
                gap(serial);
            }
            (t.elapsed() - serial * PASSES).as_secs_f64() * 1e6 / f64::from(PASSES)
        };
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("a pool");
        let team = Team::new(2);
        for serial in [Duration::ZERO, Duration::from_micros(20)] {
            let alone = per_pass(&|| work(0, ITEMS), serial);
            let team =
                per_pass(&|| team.run(&|t| work(t * ITEMS / 2, (t + 1) * ITEMS / 2)), serial);
            let rayon = pool.install(|| {
                per_pass(
                    &|| {
                        rayon::broadcast(|c| {
                            work(c.index() * ITEMS / 2, (c.index() + 1) * ITEMS / 2)
                        });
                    },
                    serial,
                )
            });
            println!(
                "{serial:?} between passes: one thread {alone:.2} µs, team {team:.2} µs, \
                 rayon::broadcast {rayon:.2} µs per pass"
            );
        }
    }

    #[test]
    fn callers_outside_pools_share_one_team_and_a_busy_one_runs_serially() {
        use std::sync::Barrier;
        let (held, checked) = (Barrier::new(2), Barrier::new(2));
        std::thread::scope(|scope| {
            scope.spawn(|| {
                // Other tests may hold the shared team for a moment: wait for it.
                let deadline = Instant::now() + Duration::from_secs(30);
                loop {
                    let got = with_team(2, |t| {
                        let Some(team) = t else { return false };
                        assert_eq!(team.size(), 2);
                        held.wait();
                        checked.wait();
                        true
                    });
                    if got {
                        break;
                    }
                    assert!(Instant::now() < deadline, "the shared team stayed busy");
                    std::thread::sleep(Duration::from_millis(1));
                }
            });
            held.wait();
            let busy = with_team(2, |t| t.is_none());
            checked.wait();
            assert!(busy, "a second caller outside pools got a team of its own");
        });
    }
}
