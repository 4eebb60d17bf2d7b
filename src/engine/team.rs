//! A team of two threads for the step loop: the calling thread and one persistent worker that
//! spin-waits for work.
//!
//! Why not rayon or a thread per step: a step of the default funnel takes a few hundred
//! microseconds, and waking a sleeping worker costs about 20 us in this virtual machine (the
//! performance issue measured it), so the worker spins while a run is going on and parks only
//! after `SPIN_BEFORE_PARK` without work (between phases, while output is written).
//!
//! [`Team::join`] is a fork–join of two closures: the worker runs the second, the caller the
//! first, and `join` returns when both are done. The closures may borrow from the caller's
//! stack: `join` does not return before the worker has finished with them.

use std::any::Any;
use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::{JoinHandle, Thread};
use std::time::{Duration, Instant};

/// How long the worker spins without work before it parks.
const SPIN_BEFORE_PARK: Duration = Duration::from_millis(2);
/// Spin iterations between yields of a waiting thread (about 10 us).
const YIELD_EVERY: u32 = 1 << 12;

/// A type-erased `FnOnce` handed to the worker: `call(data)` runs it once.
#[derive(Clone, Copy)]
struct Job {
    call: unsafe fn(*mut ()),
    data: *mut (),
}

struct Shared {
    /// Incremented by the caller when a job is published.
    posted: AtomicU64,
    /// Set to `posted` by the worker when that job is done.
    done: AtomicU64,
    /// The worker is parked (or about to park) and must be unparked.
    sleeping: AtomicBool,
    stop: AtomicBool,
    /// Written by the caller before `posted` is incremented, read by the worker after; the
    /// Release/Acquire pair on `posted` orders the accesses.
    job: UnsafeCell<Option<Job>>,
    /// A panic of the worker's closure, handed back to the caller.
    panic: UnsafeCell<Option<Box<dyn Any + Send>>>,
}

// SAFETY: `job` and `panic` are only accessed under the posted/done protocol above: the caller
// writes `job` while the worker waits, the worker reads it and writes `panic` while the caller
// waits for `done`.
unsafe impl Sync for Shared {}
unsafe impl Send for Shared {}

/// The calling thread plus one spinning worker.
pub struct Team {
    shared: Arc<Shared>,
    worker: Option<JoinHandle<()>>,
    worker_thread: Thread,
}

impl std::fmt::Debug for Team {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Team(2 threads)")
    }
}

impl Team {
    /// Starts the worker thread. Fails only if the OS refuses a thread.
    pub fn new() -> std::io::Result<Self> {
        let shared = Arc::new(Shared {
            posted: AtomicU64::new(0),
            done: AtomicU64::new(0),
            sleeping: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            job: UnsafeCell::new(None),
            panic: UnsafeCell::new(None),
        });
        let s = shared.clone();
        let worker = std::thread::Builder::new()
            .name("freshdem-worker".into())
            .spawn(move || worker_loop(&s))?;
        let worker_thread = worker.thread().clone();
        Ok(Team {
            shared,
            worker: Some(worker),
            worker_thread,
        })
    }

    /// Runs `a` on this thread and `b` on the worker; returns when both have finished. A panic
    /// in either is resumed here after both are done.
    pub fn join<A: FnOnce(), B: FnOnce() + Send>(&self, a: A, b: B) {
        unsafe fn call<B: FnOnce()>(data: *mut ()) {
            // SAFETY: `data` points to the `Option<B>` on the caller's stack below, alive until
            // `done` is seen.
            let f = unsafe { &mut *(data as *mut Option<B>) };
            if let Some(f) = f.take() {
                f();
            }
        }
        let mut b = Some(b);
        let sh = &*self.shared;
        // SAFETY: the worker is idle (done == posted), so nobody reads `job` now.
        unsafe {
            *sh.job.get() = Some(Job {
                call: call::<B>,
                data: &mut b as *mut Option<B> as *mut (),
            });
        }
        // SeqCst on both sides of the sleeping/posted handshake (see worker_loop)
        let ticket = sh.posted.fetch_add(1, Ordering::SeqCst) + 1;
        if sh.sleeping.load(Ordering::SeqCst) {
            self.worker_thread.unpark();
        }
        let mine = std::panic::catch_unwind(std::panic::AssertUnwindSafe(a));
        let mut spins = 0u32;
        while sh.done.load(Ordering::Acquire) != ticket {
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(YIELD_EVERY) {
                // the worker may have been descheduled (another process on its core): give the
                // core away instead of spinning through a whole time slice
                std::thread::yield_now();
            } else {
                std::hint::spin_loop();
            }
        }
        // SAFETY: the worker finished this job and waits for the next one.
        let theirs = unsafe { (*sh.panic.get()).take() };
        if let Err(p) = mine {
            std::panic::resume_unwind(p);
        }
        if let Some(p) = theirs {
            std::panic::resume_unwind(p);
        }
    }

    /// Mean wall time of `rounds` empty joins (ns): the cost of handing work to the worker and
    /// seeing it done, two trips of a cache line between the two cores. It depends on where
    /// the two (virtual) CPUs sit: the benchmark prints it beside the two-thread figures.
    pub fn round_trip_ns(&self, rounds: u32) -> f64 {
        let t0 = Instant::now();
        for _ in 0..rounds {
            self.join(|| {}, || {});
        }
        t0.elapsed().as_secs_f64() * 1e9 / f64::from(rounds.max(1))
    }
}

fn worker_loop(sh: &Shared) {
    let mut seen = 0u64;
    let mut idle_since = Instant::now();
    let mut spins = 0u32;
    loop {
        let posted = sh.posted.load(Ordering::Acquire);
        if posted != seen {
            seen = posted;
            // SAFETY: the caller wrote `job` before publishing `posted` and waits for `done`.
            let job = unsafe { (*sh.job.get()).take() };
            if let Some(job) = job {
                let r = std::panic::catch_unwind(|| unsafe { (job.call)(job.data) });
                if let Err(p) = r {
                    // SAFETY: the caller reads `panic` only after `done`.
                    unsafe { *sh.panic.get() = Some(p) };
                }
            }
            sh.done.store(seen, Ordering::Release);
            idle_since = Instant::now();
            spins = 0;
            continue;
        }
        if sh.stop.load(Ordering::Acquire) {
            return;
        }
        spins += 1;
        if spins.is_multiple_of(1024) && idle_since.elapsed() > SPIN_BEFORE_PARK {
            sh.sleeping.store(true, Ordering::SeqCst);
            // re-check after announcing sleep: a job posted in between is not missed, and a
            // stray unpark only ends one park early
            if sh.posted.load(Ordering::SeqCst) == seen && !sh.stop.load(Ordering::SeqCst) {
                std::thread::park_timeout(Duration::from_millis(100));
            }
            sh.sleeping.store(false, Ordering::SeqCst);
            idle_since = Instant::now();
        } else if spins.is_multiple_of(YIELD_EVERY) {
            std::thread::yield_now();
        } else {
            std::hint::spin_loop();
        }
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        self.worker_thread.unpark();
        if let Some(h) = self.worker.take() {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_halves_run_and_borrow_the_callers_data() {
        let team = Team::new().unwrap();
        let mut v = vec![0u64; 1000];
        for round in 0..2000u64 {
            let (a, b) = v.split_at_mut(500);
            team.join(
                || a.iter_mut().for_each(|x| *x += round),
                || b.iter_mut().for_each(|x| *x += 2 * round),
            );
        }
        let s: u64 = (0..2000u64).sum();
        assert!(v[..500].iter().all(|&x| x == s));
        assert!(v[500..].iter().all(|&x| x == 2 * s));
    }

    #[test]
    fn the_worker_wakes_after_parking() {
        let team = Team::new().unwrap();
        std::thread::sleep(Duration::from_millis(20)); // the worker parks
        let hit = AtomicBool::new(false);
        team.join(|| {}, || hit.store(true, Ordering::SeqCst));
        assert!(hit.load(Ordering::SeqCst));
    }

    #[test]
    fn a_worker_panic_reaches_the_caller() {
        let team = Team::new().unwrap();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            team.join(|| {}, || panic!("worker failed"))
        }));
        assert!(r.is_err());
        // and the team still works
        let hit = AtomicBool::new(false);
        team.join(|| {}, || hit.store(true, Ordering::SeqCst));
        assert!(hit.load(Ordering::SeqCst));
    }
}
