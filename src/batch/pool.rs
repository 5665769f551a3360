//! The worker pool of one batch: K simulation threads take env ids from a queue, run that slot's
//! pending command, and report the id back. K − 1 of them are workers; the K-th is the caller,
//! which runs jobs while it waits for a step (or a recv) to complete, so no core idles and the
//! first job starts without a wake-up. Queues are allocated once (capacity N), so a step
//! allocates nothing. A panicking env is caught and reported; the workers live on.

use std::collections::VecDeque;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;

use super::slot::{Phase, Slot};

struct Queues {
    pending: VecDeque<usize>,
    completed: VecDeque<usize>,
    shutdown: bool,
}

pub(super) struct Shared {
    pub slots: Vec<Mutex<Slot>>,
    queues: Mutex<Queues>,
    work: Condvar,
    done: Condvar,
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
            }),
            work: Condvar::new(),
            done: Condvar::new(),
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
        drop(q);
        self.shared.work.notify_all();
    }

    /// Waits until at least `count` envs have completed, then hands the first `count` of them
    /// (in completion order) to `take`. While work is pending the calling thread runs jobs
    /// itself instead of sleeping: no wake-up latency before the first job, and the caller's
    /// core is not idle during a synchronous step.
    pub fn wait_completed(&self, count: usize, mut take: impl FnMut(usize)) {
        let mut q = lock(&self.shared.queues);
        while q.completed.len() < count {
            if let Some(id) = q.pending.pop_front() {
                drop(q);
                run_job(&self.shared, id);
                q = lock(&self.shared.queues);
                continue;
            }
            q = self.shared.done.wait(q).unwrap_or_else(|e| e.into_inner());
        }
        for _ in 0..count {
            let id = q.completed.pop_front().expect("counted above");
            take(id);
        }
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        lock(&self.shared.queues).shutdown = true;
        self.shared.work.notify_all();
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
                    break id;
                }
                q = shared.work.wait(q).unwrap_or_else(|e| e.into_inner());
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
    lock(&shared.queues).completed.push_back(id);
    shared.done.notify_all();
}
