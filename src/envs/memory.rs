//! Memory budgets: the bytes of a session's MuJoCo models and `mjData` arenas, checked before
//! they are allocated against a per-session and a server-wide budget.
//!
//! A [`MemoryBudget`] is the server's; each session draws on it through its own
//! [`SessionMemory`], which the [`super::EnvContext`] the session's envs are made in charges
//! for every model it compiles: the model's bytes plus one `mjData` per env. The charge comes
//! before the model's `mjData` are made (and, for a model compiled in a child process, before
//! the model is loaded); what does not fit is refused with [`Error::LimitExceeded`] naming the
//! bytes asked and allowed. A session's charge returns to the budget when its [`SessionMemory`]
//! is dropped, i.e. when the session is gone (closed, reclaimed after its client vanished, or
//! freed at shutdown).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use crate::{Error, Result};

/// Bytes as a reader takes them in: "13.2 MiB (13 841 920 bytes)".
pub fn describe_bytes(bytes: u64) -> String {
    let mib = bytes as f64 / (1u64 << 20) as f64;
    if mib >= 1024.0 {
        format!("{:.1} GiB ({bytes} bytes)", mib / 1024.0)
    } else {
        format!("{mib:.1} MiB ({bytes} bytes)")
    }
}

/// The server-wide budget and what live sessions hold of it.
#[derive(Debug)]
pub struct MemoryBudget {
    limit: u64,
    session_limit: u64,
    used: AtomicU64,
}

impl MemoryBudget {
    /// A budget of `limit` bytes over all sessions, `session_limit` bytes for any one.
    pub fn new(limit: u64, session_limit: u64) -> Arc<MemoryBudget> {
        Arc::new(MemoryBudget { limit, session_limit, used: AtomicU64::new(0) })
    }

    /// Bytes over all sessions.
    pub fn limit(&self) -> u64 {
        self.limit
    }

    /// Bytes for one session.
    pub fn session_limit(&self) -> u64 {
        self.session_limit
    }

    /// Bytes the live sessions hold.
    pub fn used(&self) -> u64 {
        self.used.load(Ordering::SeqCst)
    }

    /// Takes `bytes` if they fit, atomically (racing sessions cannot overshoot together).
    fn take(&self, bytes: u64) -> std::result::Result<(), u64> {
        self.used
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |used| {
                used.checked_add(bytes).filter(|&after| after <= self.limit)
            })
            .map(|_| ())
    }

    fn give_back(&self, bytes: u64) {
        self.used.fetch_sub(bytes, Ordering::SeqCst);
    }
}

/// What one session holds of a [`MemoryBudget`]; returned to it on drop.
#[derive(Debug)]
pub struct SessionMemory {
    budget: Arc<MemoryBudget>,
    charged: AtomicU64,
}

impl SessionMemory {
    /// A session that holds nothing yet.
    pub fn new(budget: Arc<MemoryBudget>) -> SessionMemory {
        SessionMemory { budget, charged: AtomicU64::new(0) }
    }

    /// Bytes this session holds.
    pub fn charged(&self) -> u64 {
        self.charged.load(Ordering::SeqCst)
    }

    /// Bytes this session could still take under its own budget (the server's may allow less).
    pub fn session_room(&self) -> u64 {
        self.budget.session_limit.saturating_sub(self.charged())
    }

    /// Bytes this session could take now: the least of its own room and what the server's budget
    /// has free.
    pub fn room(&self) -> u64 {
        self.session_room().min(self.budget.limit.saturating_sub(self.budget.used()))
    }

    /// Takes `bytes` for `what` (e.g. "model x.xml: 0.1 MiB + 40 envs × 13.2 MiB of mjData").
    ///
    /// # Errors
    /// [`Error::LimitExceeded`] when the session would exceed its own budget, or all sessions
    /// together the server's; nothing is taken then.
    pub fn charge(&self, bytes: u64, what: &str) -> Result<()> {
        let before = self.charged();
        let asked = before.saturating_add(bytes);
        let session_limit = self.budget.session_limit;
        if asked > session_limit {
            return Err(Error::LimitExceeded(format!(
                "this session's MuJoCo memory would be {} ({what}), over this server's per-session memory \
                 budget of {} (serve --max-session-memory-bytes); use fewer envs or a smaller model",
                describe_bytes(asked),
                describe_bytes(session_limit)
            )));
        }
        if let Err(used) = self.budget.take(bytes) {
            return Err(Error::LimitExceeded(format!(
                "this session needs {} more ({what}), but {} of this server's memory budget of {} are held by \
                 other sessions (serve --max-memory-bytes); try again when sessions have closed",
                describe_bytes(bytes),
                describe_bytes(used),
                describe_bytes(self.budget.limit)
            )));
        }
        self.charged.fetch_add(bytes, Ordering::SeqCst);
        Ok(())
    }
}

impl Drop for SessionMemory {
    fn drop(&mut self) {
        self.budget.give_back(self.charged());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn charges_are_refused_past_either_budget_and_returned_on_drop() {
        let budget = MemoryBudget::new(1000, 600);
        let a = SessionMemory::new(Arc::clone(&budget));
        a.charge(500, "a").unwrap();
        let over_session = a.charge(101, "a2").unwrap_err().to_string();
        assert!(over_session.contains("601 bytes") && over_session.contains("600 bytes"), "{over_session}");
        assert_eq!(a.charged(), 500, "a refused charge takes nothing");
        let b = SessionMemory::new(Arc::clone(&budget));
        let over_server = b.charge(501, "b").unwrap_err().to_string();
        assert!(over_server.contains("501 bytes") && over_server.contains("1000 bytes"), "{over_server}");
        b.charge(500, "b").unwrap();
        assert_eq!(budget.used(), 1000);
        drop(a);
        assert_eq!(budget.used(), 500, "a's charge came back");
        b.charge(100, "b2").unwrap();
        drop(b);
        assert_eq!(budget.used(), 0);
    }

    #[test]
    fn racing_charges_never_overshoot_the_server_budget() {
        let budget = MemoryBudget::new(100, 100);
        let sessions: Vec<_> = (0..8).map(|_| SessionMemory::new(Arc::clone(&budget))).collect();
        std::thread::scope(|s| {
            for m in &sessions {
                s.spawn(move || {
                    for _ in 0..100 {
                        let _ = m.charge(1, "x");
                    }
                });
            }
        });
        assert_eq!(budget.used(), 100);
        assert_eq!(sessions.iter().map(SessionMemory::charged).sum::<u64>(), 100);
    }
}
