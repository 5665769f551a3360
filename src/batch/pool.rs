//! The worker pool of one batch: K simulation threads take env ids from a queue, run that slot's
//! pending command, and report the id back. K − 1 of them are workers; the K-th is the caller,
//! which runs jobs while it waits for a step (or a recv) to complete, so no core idles and the
//! first job starts without a wake-up. Queues are allocated once (capacity N), so a step
//! allocates nothing. A panicking env is caught and reported; the workers live on.
//!
//! Waking a sleeping thread costs a futex call by the waker and tens of µs of latency for the
//! woken on a VM, against jobs of 10–100 µs. So a thread about to sleep spins first for up to
//! [`SPIN`] (the next step's jobs, or the last completion, usually come within that), and
//! condvars are signalled only when someone sleeps on them (counted under the queues' lock).

use std::collections::VecDeque;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long a thread spins for work (a worker) or for a completion (the caller) before it sleeps.
const SPIN: Duration = Duration::from_micros(50);

/// How often a caller given an interrupt check asks it (between jobs, and while it waits).
const INTERRUPT_POLL: Duration = Duration::from_millis(20);

/// A check the caller asks while it waits, e.g. "did the user press Ctrl-C?" (true: stop).
pub type InterruptCheck = dyn Fn() -> bool + Send + Sync;

/// What an interrupted wait left: the envs whose jobs completed (their results were not taken).
/// Jobs not started were dropped; jobs running on workers were waited for.
pub(super) struct Interrupted {
    pub completed: Vec<usize>,
}

use super::slot::{Phase, Slot};

struct Queues {
    pending: VecDeque<usize>,
    completed: VecDeque<usize>,
    shutdown: bool,
    /// Workers asleep on `work`.
    sleeping_workers: usize,
    /// The caller is asleep on `done`.
    caller_sleeping: bool,
    /// Jobs taken from `pending` and not yet in `completed`.
    running: usize,
}

pub(super) struct Shared {
    pub slots: Vec<Mutex<Slot>>,
    queues: Mutex<Queues>,
    work: Condvar,
    done: Condvar,
    /// Jobs queued (`pending.len()`), or completed (`completed.len()`), written under the lock
    /// and read without it by spinning threads (a hint: they take the lock before acting).
    pending_hint: AtomicUsize,
    completed_hint: AtomicUsize,
}

/// Spins until `ready()` or [`SPIN`] has passed; true when ready.
fn spin_until(ready: impl Fn() -> bool) -> bool {
    let start = Instant::now();
    loop {
        for _ in 0..64 {
            if ready() {
                return true;
            }
            std::hint::spin_loop();
        }
        if start.elapsed() >= SPIN {
            return ready();
        }
    }
}

/// Locks a mutex, recovering the data if a previous holder panicked (the slot's own state
/// records such failures as `Phase::Broken`).
pub(super) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

pub(super) struct Pool {
    pub shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
    threads: usize,
}

impl Pool {
    pub fn new(slots: Vec<Slot>, threads: usize) -> Pool {
        let n = slots.len();
        let shared = Arc::new(Shared {
            slots: slots.into_iter().map(Mutex::new).collect(),
            queues: Mutex::new(Queues {
                pending: VecDeque::with_capacity(n),
                completed: VecDeque::with_capacity(n),
                shutdown: false,
                sleeping_workers: 0,
                caller_sleeping: false,
                running: 0,
            }),
            work: Condvar::new(),
            done: Condvar::new(),
            pending_hint: AtomicUsize::new(0),
            completed_hint: AtomicUsize::new(0),
        });
        let threads = threads.max(1);
        let workers = (1..threads)
            .map(|w| {
                let shared = Arc::clone(&shared);
                std::thread::Builder::new()
                    .name(format!("ferrogym-sim-{w}"))
                    .spawn(move || worker(&shared))
                    .expect("spawn a simulation worker")
            })
            .collect();
        Pool { shared, workers, threads }
    }

    /// Simulation threads: the workers plus the caller.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Queues env ids whose slots hold their command.
    pub fn submit(&self, ids: impl IntoIterator<Item = usize>) {
        let mut q = lock(&self.shared.queues);
        q.pending.extend(ids);
        self.shared.pending_hint.store(q.pending.len(), Ordering::Release);
        let wake = q.sleeping_workers > 0;
        drop(q);
        if wake {
            self.shared.work.notify_all();
        }
    }

    /// Waits until at least `count` envs have completed, then hands the first `count` of them
    /// (in completion order) to `take`. While work is pending the calling thread runs jobs
    /// itself instead of sleeping: no wake-up latency before the first job, and the caller's
    /// core is not idle during a synchronous step.
    ///
    /// With `interrupt`, the caller asks it every [`INTERRUPT_POLL`] (between jobs, and waking
    /// from its sleep to do so); when it answers true, the jobs not started are dropped, those
    /// running are waited for (at most one env job per worker), and the envs that completed
    /// are returned untaken.
    pub fn wait_completed(
        &self,
        count: usize,
        mut take: impl FnMut(usize),
        interrupt: Option<&InterruptCheck>,
    ) -> Result<(), Interrupted> {
        let shared = &*self.shared;
        let mut next_check = interrupt.map(|_| Instant::now() + INTERRUPT_POLL);
        let mut q = lock(&shared.queues);
        while q.completed.len() < count {
            if let (Some(check), Some(at)) = (interrupt, next_check) {
                if Instant::now() >= at {
                    drop(q);
                    if check() {
                        return Err(self.cancel());
                    }
                    next_check = Some(Instant::now() + INTERRUPT_POLL);
                    q = lock(&shared.queues);
                    continue;
                }
            }
            if let Some(id) = q.pending.pop_front() {
                q.running += 1;
                shared.pending_hint.store(q.pending.len(), Ordering::Release);
                drop(q);
                run_job(shared, id);
                q = lock(&shared.queues);
                continue;
            }
            // The last jobs run on the workers: spin for their completion before sleeping.
            drop(q);
            spin_until(|| shared.completed_hint.load(Ordering::Acquire) >= count);
            q = lock(&shared.queues);
            if q.completed.len() >= count || !q.pending.is_empty() {
                continue;
            }
            q.caller_sleeping = true;
            q = match next_check {
                None => shared.done.wait(q).unwrap_or_else(|e| e.into_inner()),
                Some(at) => {
                    let left = at.saturating_duration_since(Instant::now());
                    shared.done.wait_timeout(q, left).unwrap_or_else(|e| e.into_inner()).0
                }
            };
            q.caller_sleeping = false;
        }
        for _ in 0..count {
            let id = q.completed.pop_front().expect("counted above");
            take(id);
        }
        shared.completed_hint.store(q.completed.len(), Ordering::Release);
        Ok(())
    }

    /// Drops the jobs not started, waits for the running ones, and takes every completed id.
    fn cancel(&self) -> Interrupted {
        let shared = &*self.shared;
        let mut q = lock(&shared.queues);
        q.pending.clear();
        shared.pending_hint.store(0, Ordering::Release);
        while q.running > 0 {
            q.caller_sleeping = true;
            q = shared.done.wait(q).unwrap_or_else(|e| e.into_inner());
            q.caller_sleeping = false;
        }
        let completed = q.completed.drain(..).collect();
        shared.completed_hint.store(0, Ordering::Release);
        Interrupted { completed }
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        lock(&self.shared.queues).shutdown = true;
        self.shared.work.notify_all();
        // A worker spinning sees shutdown once it takes the lock (at most SPIN later).
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

fn worker(shared: &Shared) {
    loop {
        let id = {
            let mut q = lock(&shared.queues);
            loop {
                if q.shutdown {
                    return;
                }
                if let Some(id) = q.pending.pop_front() {
                    q.running += 1;
                    shared.pending_hint.store(q.pending.len(), Ordering::Release);
                    break id;
                }
                // The next step's jobs usually come soon: spin for them before sleeping.
                drop(q);
                let queued = spin_until(|| shared.pending_hint.load(Ordering::Acquire) > 0);
                q = lock(&shared.queues);
                if queued || !q.pending.is_empty() || q.shutdown {
                    continue;
                }
                q.sleeping_workers += 1;
                q = shared.work.wait(q).unwrap_or_else(|e| e.into_inner());
                q.sleeping_workers -= 1;
            }
        };
        run_job(shared, id);
    }
}

/// Runs env `id`'s pending command, catching a panic, and reports it completed.
fn run_job(shared: &Shared, id: usize) {
    {
        let mut slot = lock(&shared.slots[id]);
        if let Err(panic) = catch_unwind(AssertUnwindSafe(|| slot.run())) {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            slot.phase = Phase::Broken;
            slot.error = Some(format!("env {id} panicked: {what}"));
        }
    }
    let mut q = lock(&shared.queues);
    q.running -= 1;
    q.completed.push_back(id);
    shared.completed_hint.store(q.completed.len(), Ordering::Release);
    let wake = q.caller_sleeping;
    drop(q);
    if wake {
        shared.done.notify_all();
    }
}
