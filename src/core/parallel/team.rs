//! The threads that run the passes of a step: a team of `size − 1` workers beside the calling
//! thread, which stay awake between passes ([`Team::run`]).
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
//! The calling thread publishes the pass as a borrowed closure and runs it itself; a worker
//! joins the pass if it is still open when the worker sees it. When the caller's own call
//! returns it closes the pass and waits only for the workers that joined (also when its call
//! panics), so the closure outlives every use, and a worker the operating system has not run
//! (a busy machine, another process's threads) delays nothing: the caller's call finishes the
//! pass without it. A worker's panic is caught and resumed on the calling thread.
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

/// In [`Shared::gate`]: the pass is open to workers.
const OPEN: u64 = 1 << 31;
/// In [`Shared::gate`]: the workers that joined the pass and have not finished it.
const JOINED: u64 = OPEN - 1;

struct Shared {
    /// The number of the current pass, set to start one (and incremented to stop).
    epoch: AtomicU64,
    stop: AtomicBool,
    /// The low 32 bits of the current pass's number (above bit 32), [`OPEN`] while workers may
    /// join it, and the count of [`JOINED`] workers.
    gate: AtomicU64,
    /// The current pass; written by the calling thread only while no worker runs one (before
    /// the gate opens with release, after it closed and no joined worker was left).
    job: UnsafeCell<Option<*const Job>>,
    /// Workers parked (or about to) on `wake`.
    sleepers: AtomicUsize,
    lock: Mutex<()>,
    wake: Condvar,
    /// The first panic of a worker in the current pass.
    panic: Mutex<Option<Box<dyn Any + Send>>>,
    /// Tests hold it to keep workers from joining, as a system that does not run them would.
    #[cfg(test)]
    hold: Mutex<()>,
}

// SAFETY: `job` is written only between passes (see the field) and read by workers after the
// epoch's acquire load that follows the write; the closure it points to is `Sync`.
unsafe impl Sync for Shared {}
unsafe impl Send for Shared {}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A team of threads that runs passes: the calling thread and the workers that join in time.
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
            gate: AtomicU64::new(0),
            job: UnsafeCell::new(None),
            sleepers: AtomicUsize::new(0),
            lock: Mutex::new(()),
            wake: Condvar::new(),
            panic: Mutex::new(None),
            #[cfg(test)]
            hold: Mutex::new(()),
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

    /// Run a pass: `job(0)` on the calling thread, and `job(t)` on each worker t (1..size())
    /// that joins in time; return when every call has finished. The calls must together do the
    /// pass's work, and the caller's alone must be able to do all of it (workers may not come).
    /// A panic in any of them is resumed here. `&mut`: one pass at a time.
    pub fn run(&mut self, job: &(dyn Fn(usize) + Sync)) {
        let s = &*self.shared;
        // SAFETY: the lifetime is erased for the workers' copy of the pointer; this function
        // does not return (nor unwind, see `Closed`) before every worker that joined has
        // finished with it, and no other worker reads it.
        let erased: *const Job =
            unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync), &'static Job>(job) };
        // SAFETY: the gate is closed and no worker is joined, so none reads `job`.
        unsafe { *s.job.get() = Some(erased) };
        let pass = s.epoch.load(Ordering::Relaxed).wrapping_add(1);
        s.gate.store(tag(pass), Ordering::Release);
        s.epoch.store(pass, Ordering::SeqCst);
        wake_sleepers(s);
        {
            let _closed = Closed(s);
            job(0);
        }
        if let Some(p) = lock(&s.panic).take() {
            resume_unwind(p);
        }
    }
}

/// The gate of pass `pass`, open, nobody joined.
fn tag(pass: u64) -> u64 {
    (pass << 32) | OPEN
}

/// Join pass `pass` if it is still open.
fn join(s: &Shared, pass: u64) -> bool {
    let mut g = s.gate.load(Ordering::Acquire);
    loop {
        if g & !JOINED != tag(pass) {
            return false;
        }
        match s.gate.compare_exchange_weak(g, g + 1, Ordering::AcqRel, Ordering::Acquire) {
            Ok(_) => return true,
            Err(now) => g = now,
        }
    }
}

/// Closes the pass when dropped and waits until the workers that joined it have finished.
struct Closed<'a>(&'a Shared);

impl Drop for Closed<'_> {
    fn drop(&mut self) {
        self.0.gate.fetch_and(!OPEN, Ordering::AcqRel);
        let mut spins = 0;
        while self.0.gate.load(Ordering::Acquire) & JOINED != 0 {
            back_off(&mut spins);
        }
    }
}

/// One round of waiting: [`SPINS`] busy rounds, then a `yield` each (another thread of the
/// machine may need this processor). Returns whether it yielded.
fn back_off(spins: &mut u32) -> bool {
    if *spins < SPINS {
        *spins += 1;
        std::hint::spin_loop();
        false
    } else {
        std::thread::yield_now();
        true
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

/// A worker: wait for each pass, join it if it is still open, run it, leave.
fn work(s: &Shared, index: usize) {
    IN_TEAM.with(|t| t.set(true));
    let mut seen = 0;
    loop {
        seen = next_epoch(s, seen);
        if s.stop.load(Ordering::SeqCst) {
            return;
        }
        #[cfg(test)]
        drop(lock(&s.hold));
        if !join(s, seen) {
            continue;
        }
        // SAFETY: written before the gate opened (release), which the join acquired; the
        // closure lives until the caller has seen this worker leave, below.
        if let Some(job) = unsafe { *s.job.get() } {
            let job = unsafe { &*job };
            if let Err(p) = catch_unwind(AssertUnwindSafe(|| job(index))) {
                lock(&s.panic).get_or_insert(p);
            }
        }
        s.gate.fetch_sub(1, Ordering::Release);
    }
}

/// The epoch after `seen`: spinning, then yielding, then parked.
fn next_epoch(s: &Shared, seen: u64) -> u64 {
    let start = Instant::now();
    let mut spins = 0;
    loop {
        let e = s.epoch.load(Ordering::Acquire);
        if e != seen {
            return e;
        }
        if back_off(&mut spins) && start.elapsed() >= PARK_AFTER {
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
pub fn with_team<T>(size: usize, f: impl FnOnce(Option<&mut Team>) -> T) -> T {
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
fn sized(slot: &mut Option<Team>, size: usize) -> &mut Team {
    if slot.as_ref().is_none_or(|t| t.size() != size) {
        *slot = None;
    }
    slot.get_or_insert_with(|| Team::new(size))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicU64, AtomicUsize};

    /// Until `deadline` (a loaded machine may be slow to run a thread), whether `cond` holds.
    fn eventually(cond: impl Fn() -> bool) -> bool {
        let deadline = Instant::now() + Duration::from_secs(10);
        while !cond() {
            if Instant::now() > deadline {
                return false;
            }
            std::thread::yield_now();
        }
        true
    }

    #[test]
    fn every_item_of_every_pass_is_done_once_by_whoever_joins() {
        let mut team = Team::new(3);
        assert_eq!(team.size(), 3);
        let calls: Vec<AtomicUsize> = (0..3).map(|_| AtomicUsize::new(0)).collect();
        let done: Vec<AtomicUsize> = (0..64).map(|_| AtomicUsize::new(0)).collect();
        for _ in 0..1000 {
            let next = AtomicUsize::new(0);
            team.run(&|t| {
                calls[t].fetch_add(1, Ordering::Relaxed);
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(d) = done.get(k) else { break };
                    d.fetch_add(1, Ordering::Relaxed);
                }
            });
        }
        assert!(done.iter().all(|d| d.load(Ordering::Relaxed) == 1000), "each item once a pass");
        assert_eq!(calls[0].load(Ordering::Relaxed), 1000, "the caller runs every pass");
        assert!(calls[1..].iter().all(|c| c.load(Ordering::Relaxed) <= 1000));
    }

    #[test]
    fn a_worker_that_does_not_come_delays_nothing() {
        let team = Team::new(2);
        let calls: Arc<[AtomicUsize; 2]> = Arc::new([AtomicUsize::new(0), AtomicUsize::new(0)]);
        // The worker cannot join while this is held (as if the system did not run it).
        let shared = Arc::clone(&team.shared);
        let held = lock(&shared.hold);
        let (done, finished) = std::sync::mpsc::channel();
        let c = Arc::clone(&calls);
        std::thread::spawn(move || {
            let mut team = team;
            for _ in 0..100 {
                team.run(&|t| {
                    c[t].fetch_add(1, Ordering::Relaxed);
                });
            }
            let _ = done.send(team);
        });
        // A caller that waited for the held worker would never get here: fail, not hang.
        let mut team = finished
            .recv_timeout(Duration::from_secs(30))
            .expect("the passes finished without the held worker");
        assert_eq!(calls[0].load(Ordering::Relaxed), 100);
        assert_eq!(calls[1].load(Ordering::Relaxed), 0, "the passes closed without it");
        drop(held);
        // Released, it joins the next passes that are open long enough, and only those.
        team.run(&|t| {
            calls[t].fetch_add(1, Ordering::Relaxed);
            if t == 0 {
                assert!(eventually(|| calls[1].load(Ordering::Relaxed) == 1), "the worker joins");
            }
        });
        assert_eq!(calls[1].load(Ordering::Relaxed), 1);
    }

    #[test]
    fn parked_workers_wake_for_the_next_pass() {
        let mut team = Team::new(2);
        for round in 1..=3 {
            let worker = AtomicUsize::new(0);
            assert!(
                eventually(|| team.shared.sleepers.load(Ordering::SeqCst) == 1),
                "the worker parked before pass {round}"
            );
            // The caller's call waits for the parked worker to come.
            team.run(&|t| {
                if t == 1 {
                    worker.fetch_add(1, Ordering::Relaxed);
                } else {
                    assert!(eventually(|| worker.load(Ordering::Relaxed) == 1), "it woke");
                }
            });
        }
    }

    #[test]
    fn a_workers_panic_reaches_the_caller_and_the_team_goes_on() {
        let mut team = Team::new(2);
        let came = AtomicBool::new(false);
        let r = catch_unwind(AssertUnwindSafe(|| {
            team.run(&|t| {
                if t == 1 {
                    came.store(true, Ordering::SeqCst);
                    panic!("in the worker");
                }
                assert!(eventually(|| came.load(Ordering::SeqCst)));
            })
        }));
        let msg = r.expect_err("the panic is resumed").downcast::<&str>().map(|m| *m);
        assert_eq!(msg.ok(), Some("in the worker"));
        let hits = AtomicUsize::new(0);
        team.run(&|_| {
            hits.fetch_add(1, Ordering::Relaxed);
        });
        assert!(hits.load(Ordering::Relaxed) >= 1);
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
                assert!(inner.load(Ordering::Relaxed) >= 1);
            })
        });
    }

    /// A measurement, not a check (docs/BENCHMARKS.md, "Issue 13, eleventh step"): µs per pass
    /// of a two-thread team (`parallel::for_each`) and of `rayon::broadcast` over 1000 items, back to back and with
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
        let per_pass = |run: &mut dyn FnMut(), serial: Duration| {
            let t = Instant::now();
            for _ in 0..PASSES {
                run();
                gap(serial);
            }
            (t.elapsed() - serial * PASSES).as_secs_f64() * 1e6 / f64::from(PASSES)
        };
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("a pool");
        let mut slots = vec![(); ITEMS];
        for serial in [Duration::ZERO, Duration::from_micros(20)] {
            let alone = per_pass(&mut || work(0, ITEMS), serial);
            // The passes' own path: `parallel::for_each` on a two-thread pool's team.
            let team = pool.install(|| {
                per_pass(
                    &mut || {
                        crate::core::parallel::for_each(&mut slots, |base, s| {
                            work(base, base + s.len())
                        })
                    },
                    serial,
                )
            });
            let rayon = pool.install(|| {
                per_pass(
                    &mut || {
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
