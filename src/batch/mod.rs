//! The batch engine: N envs stepped on a worker pool, results in contiguous buffers.
//!
//! * **Buffers**: [`BatchOutput`] holds observations N×O, rewards N, terminated N, truncated N,
//!   info N×K, final observations/info (same-step autoreset), per-row env ids, episode returns
//!   and lengths. Allocated once; a step allocates nothing.
//! * **Sync**: [`Batch::step`] steps all envs and returns rows in env order.
//! * **Async** (EnvPool-style): [`Batch::send`] starts steps for some envs; [`Batch::recv`]
//!   returns the first `batch_size` envs that finished, with their ids.
//! * **Autoreset** ([`AutoresetMode`]): next-step (Gymnasium 1.x default: the action after an
//!   episode's end is consumed by the reset), same-step (the env resets within the step that
//!   ended the episode; the last observation is kept as the final observation), or disabled (a
//!   finished env must be reset explicitly, possibly as a subset).
//! * **Seeding**: a reset with seed `s` seeds env i with `s + i`; [`Batch::reset_with_seeds`]
//!   gives each env reset its own seed. Every env draws only from its own RNG and owns its own
//!   MuJoCo state, so results are bit-identical whatever the worker count and the async order.
//! * **Snapshots**: [`Batch::get_states`] / [`Batch::set_states`] save and restore envs (MuJoCo's
//!   state, the env's own, the slot's counters, row and RNG position); a restored env continues
//!   bit for bit (see `snapshot.rs`).

mod output;
mod pool;
mod slot;
mod snapshot;

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::envs::{self, Env, EnvContext, EnvSpec};
use crate::{Error, Result};
pub use output::BatchOutput;
pub use pool::InterruptCheck;
use pool::{lock, Interrupted, Pool};
use slot::{Command, Phase, Reseed, Slot};

/// What happens when an episode ends.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AutoresetMode {
    /// Gymnasium 1.x default: the step after the end resets the env and ignores its action;
    /// that row is the new episode's first observation with reward 0.
    #[default]
    NextStep,
    /// The env resets in the step that ended the episode; `final_obs`/`final_info` hold the
    /// finished episode's last observation and info.
    SameStep,
    /// No automatic reset: reset finished envs explicitly (stepping them is an error).
    Disabled,
}

impl std::str::FromStr for AutoresetMode {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "next-step" | "next_step" => Ok(AutoresetMode::NextStep),
            "same-step" | "same_step" => Ok(AutoresetMode::SameStep),
            "disabled" => Ok(AutoresetMode::Disabled),
            other => Err(Error::InvalidArgument(format!(
                "autoreset mode must be next-step, same-step or disabled; got {other:?}"
            ))),
        }
    }
}

/// How a batch runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BatchOptions {
    /// Simulation threads, counting the calling thread (which runs envs while it waits for a
    /// step); 0 means one per available core. Never more than the number of envs. Default 0.
    pub threads: usize,
    /// Autoreset rule. Default next-step.
    pub autoreset: AutoresetMode,
}

impl Default for BatchOptions {
    fn default() -> Self {
        BatchOptions { threads: 0, autoreset: AutoresetMode::NextStep }
    }
}

/// N envs of one kind, stepped together.
pub struct Batch {
    pool: Pool,
    spec: EnvSpec,
    mode: AutoresetMode,
    n: usize,
    in_flight: Vec<bool>,
    in_flight_count: usize,
    out: BatchOutput,
    // Scratch buffers, allocated once, so that steps allocate nothing.
    all_ids: Vec<usize>,
    ids: Vec<usize>,
    seen: Vec<bool>,
    /// Asked while a call waits for its envs (see [`Batch::set_interrupt_check`]).
    interrupt: Option<Arc<InterruptCheck>>,
}

impl Batch {
    /// Makes `num_envs` instances of env `env_id` with `config` (sharing one compiled model).
    ///
    /// # Errors
    /// Unknown env, invalid config, a model that fails to load, or `num_envs == 0`.
    pub fn new(
        ctx: &EnvContext,
        env_id: &str,
        config: &serde_json::Value,
        num_envs: usize,
        options: BatchOptions,
    ) -> Result<Batch> {
        if num_envs == 0 {
            return Err(Error::InvalidArgument("num_envs must be at least 1".into()));
        }
        let envs = (0..num_envs).map(|_| envs::make(ctx, env_id, config)).collect::<Result<Vec<_>>>()?;
        Batch::from_envs(envs, options)
    }

    /// Batches already-built envs (they may hold different models, e.g. different scenes) whose
    /// observation, action and info shapes agree.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when the list is empty or the shapes differ.
    pub fn from_envs(envs: Vec<Box<dyn Env>>, options: BatchOptions) -> Result<Batch> {
        let Some(first) = envs.first() else {
            return Err(Error::InvalidArgument("a batch needs at least one env".into()));
        };
        let spec = first.spec().clone();
        for (i, e) in envs.iter().enumerate() {
            let s = e.spec();
            if s.observation.shape != spec.observation.shape
                || s.action.shape != spec.action.shape
                || s.info.len() != spec.info.len()
                || s.pixels != spec.pixels
            {
                return Err(Error::InvalidArgument(format!("env {i}'s spec differs from env 0's")));
            }
        }
        let n = envs.len();
        let threads = match options.threads {
            0 => crate::sysinfo::available_cores(),
            t => t,
        }
        .min(n);
        let slots = envs.into_iter().enumerate().map(|(i, e)| Slot::new(e, i, options.autoreset)).collect();
        let pixel_bytes = spec.pixels.as_ref().map_or(0, |p| p.size());
        let out = BatchOutput::new(n, spec.observation.size(), spec.info.len(), pixel_bytes);
        Ok(Batch {
            pool: Pool::new(slots, threads),
            spec,
            mode: options.autoreset,
            n,
            in_flight: vec![false; n],
            in_flight_count: 0,
            out,
            all_ids: (0..n).collect(),
            ids: Vec::with_capacity(n),
            seen: vec![false; n],
            interrupt: None,
        })
    }

    /// The spec shared by all envs (env 0's).
    pub fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    /// Number of envs.
    pub fn num_envs(&self) -> usize {
        self.n
    }
    /// Simulation threads (workers plus the caller).
    pub fn threads(&self) -> usize {
        self.pool.threads()
    }
    /// The autoreset rule.
    pub fn autoreset(&self) -> AutoresetMode {
        self.mode
    }
    /// The last results.
    pub fn output(&self) -> &BatchOutput {
        &self.out
    }
    /// Number of envs whose async step is in flight or done but not yet received.
    pub fn in_flight(&self) -> usize {
        self.in_flight_count
    }

    /// A copy of env `i`'s MuJoCo state (for benchmarks that replay raw physics from it).
    pub fn physics_snapshot(&self, i: usize) -> crate::mujoco::Data {
        let slot = lock(&self.pool.shared.slots[i]);
        let src = slot.env.physics_data();
        let mut d = crate::mujoco::Data::new(src.model().clone());
        d.copy_from(src).expect("same model");
        d
    }

    /// Reads env `i`'s MuJoCo state in place with `f` (no copy), e.g. joint positions and
    /// actuator forces after a step.
    pub fn with_physics<R>(&self, i: usize, f: impl FnOnce(&crate::mujoco::Data) -> R) -> R {
        let slot = lock(&self.pool.shared.slots[i]);
        f(slot.env.physics_data())
    }

    /// Reads env `i` in place with `f` (its physics, cameras and markers, e.g. to render it).
    pub fn with_env<R>(&self, i: usize, f: impl FnOnce(&dyn crate::envs::Env) -> R) -> R {
        let slot = lock(&self.pool.shared.slots[i]);
        f(slot.env.as_ref())
    }

    /// The MuJoCo model of env `i` (for benchmarks).
    pub fn physics_model(&self, i: usize) -> std::sync::Arc<crate::mujoco::Model> {
        lock(&self.pool.shared.slots[i]).env.physics_model().clone()
    }

    fn check_ids(&mut self, ids: &[usize]) -> Result<()> {
        self.seen.fill(false);
        let seen = &mut self.seen;
        for &i in ids {
            if i >= self.n {
                return Err(Error::InvalidArgument(format!(
                    "env id {i} out of range: this batch has envs 0..{}",
                    self.n
                )));
            }
            if std::mem::replace(&mut seen[i], true) {
                return Err(Error::InvalidArgument(format!("env id {i} given twice")));
            }
        }
        Ok(())
    }

    fn check_idle(&self, ids: &[usize]) -> Result<()> {
        if let Some(&i) = ids.iter().find(|&&i| self.in_flight[i]) {
            return Err(Error::FailedPrecondition(format!("env {i} has an async step in flight; recv() it first")));
        }
        Ok(())
    }

    fn check_steppable(&self, ids: &[usize]) -> Result<()> {
        let mut fresh = Vec::new();
        let mut ended = Vec::new();
        for &i in ids {
            match lock(&self.pool.shared.slots[i]).phase {
                Phase::Fresh | Phase::Broken => fresh.push(i),
                Phase::Ended if self.mode == AutoresetMode::Disabled => ended.push(i),
                _ => {}
            }
        }
        if !fresh.is_empty() {
            return Err(Error::FailedPrecondition(format!(
                "envs {fresh:?} must be reset before stepping (never reset, failed, or run by an interrupted call)"
            )));
        }
        if !ended.is_empty() {
            return Err(Error::FailedPrecondition(format!(
                "envs {ended:?} finished their episode and autoreset is disabled: reset them first"
            )));
        }
        Ok(())
    }

    fn check_actions(&self, ids: usize, actions: &[f32]) -> Result<()> {
        let a = self.spec.action.size();
        if actions.len() != ids * a {
            return Err(Error::InvalidAction(format!(
                "expected {ids} × {a} = {} action values, got {}",
                ids * a,
                actions.len()
            )));
        }
        if let Some((k, v)) = actions.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::InvalidAction(format!(
                "action of env row {} element {} is {v}; every value must be finite",
                k / a.max(1),
                k % a.max(1)
            )));
        }
        Ok(())
    }

    fn gather(&mut self, row: usize, id: usize) -> Option<String> {
        let slot = lock(&self.pool.shared.slots[id]);
        let o = self.spec.observation.size();
        let k = self.spec.info.len();
        let p = slot.pixels.len();
        let out = &mut self.out;
        out.env_ids[row] = id as u32;
        out.obs[row * o..(row + 1) * o].copy_from_slice(&slot.obs);
        out.pixels[row * p..(row + 1) * p].copy_from_slice(&slot.pixels);
        out.info[row * k..(row + 1) * k].copy_from_slice(&slot.info);
        out.reward[row] = slot.reward;
        out.terminated[row] = slot.terminated;
        out.truncated[row] = slot.truncated;
        out.has_final[row] = slot.has_final;
        if slot.has_final {
            out.final_obs[row * o..(row + 1) * o].copy_from_slice(&slot.final_obs);
            out.final_info[row * k..(row + 1) * k].copy_from_slice(&slot.final_info);
            out.final_pixels[row * p..(row + 1) * p].copy_from_slice(&slot.final_pixels);
        }
        out.is_first[row] = slot.is_first;
        out.end_reason[row] = slot.end;
        out.episode_return[row] = slot.reported_return;
        out.episode_length[row] = slot.reported_length;
        slot.error.clone()
    }

    /// Copies the results of `ids` into rows 0.. of the output; fails naming every env whose
    /// command failed (the other rows are still valid).
    fn gather_rows(&mut self, ids: &[usize]) -> Result<&BatchOutput> {
        let mut errors = Vec::new();
        for (row, &id) in ids.iter().enumerate() {
            if let Some(e) = self.gather(row, id) {
                errors.push(e);
            }
        }
        self.out.rows = ids.len();
        if errors.is_empty() {
            Ok(&self.out)
        } else {
            Err(Error::Internal(errors.join("; ")))
        }
    }

    /// Runs the slots' pending commands for `ids` and waits; rows in `ids` order.
    fn run_sync(&mut self, ids: &[usize]) -> Result<&BatchOutput> {
        self.pool.submit(ids.iter().copied());
        let waited = self.pool.wait_completed(ids.len(), |_| {}, self.interrupt.as_deref());
        if let Err(i) = waited {
            return Err(self.interrupted(i));
        }
        self.gather_rows(ids)
    }

    /// A check asked every 20 ms while a step, reset or recv waits for its envs (the Python
    /// extension's: "was Ctrl-C pressed?"); None (the default) never interrupts.
    ///
    /// When it answers true, the call returns [`Error::Interrupted`] after the env jobs already
    /// running finish (one env's step each, at most): envs not yet started are left as they were
    /// (and no longer in flight), and the envs that did run are marked as needing a reset, since
    /// their rows never reached the caller.
    pub fn set_interrupt_check(&mut self, check: Option<Arc<InterruptCheck>>) {
        self.interrupt = check;
    }

    /// Puts the batch back in order after an interrupted wait (see `set_interrupt_check`).
    fn interrupted(&mut self, i: Interrupted) -> Error {
        for &id in &i.completed {
            lock(&self.pool.shared.slots[id]).phase = Phase::Broken;
        }
        self.in_flight.fill(false);
        self.in_flight_count = 0;
        Error::Interrupted(format!(
            "the call was interrupted; {} envs ran and must be reset (or restored) before stepping: {:?}",
            i.completed.len(),
            i.completed
        ))
    }

    /// Resets all envs (`env_ids = None`) or a subset; with a seed, env i is reseeded with
    /// `seed + i`, otherwise it continues its random stream. Rows are the reset envs, in the
    /// order given.
    ///
    /// # Errors
    /// Ids out of range or repeated; async steps in flight (recv them first).
    pub fn reset(&mut self, env_ids: Option<&[usize]>, seed: Option<u64>) -> Result<&BatchOutput> {
        let reseed = seed.map_or(Reseed::Continue, Reseed::Offset);
        self.reset_each(env_ids, |_| reseed)
    }

    /// Resets all envs (`env_ids = None`) or a subset, the r-th of them seeded with exactly
    /// `seeds[r]` (whatever its index). Rows are the reset envs, in the order given.
    ///
    /// # Errors
    /// As [`Batch::reset`], plus [`Error::InvalidArgument`] when `seeds` does not hold one seed
    /// per env reset.
    pub fn reset_with_seeds(&mut self, env_ids: Option<&[usize]>, seeds: &[u64]) -> Result<&BatchOutput> {
        let count = env_ids.map_or(self.n, <[usize]>::len);
        if seeds.len() != count {
            return Err(Error::InvalidArgument(format!(
                "{} seeds for a reset of {count} envs: give one seed per env reset (in env_ids order, \
                 or env order when env_ids is empty)",
                seeds.len()
            )));
        }
        self.reset_each(env_ids, |row| Reseed::Exact(seeds[row]))
    }

    /// Resets `env_ids` (all envs when `None`), the r-th of them with `reseed(r)`.
    fn reset_each(&mut self, env_ids: Option<&[usize]>, reseed: impl Fn(usize) -> Reseed) -> Result<&BatchOutput> {
        if self.in_flight_count > 0 {
            return Err(Error::FailedPrecondition(format!(
                "{} envs have async steps in flight; recv() them before a reset",
                self.in_flight_count
            )));
        }
        let mut ids = std::mem::take(&mut self.ids);
        ids.clear();
        ids.extend_from_slice(env_ids.unwrap_or(&self.all_ids));
        let result = self.check_ids(&ids).and_then(|()| {
            for (row, &i) in ids.iter().enumerate() {
                lock(&self.pool.shared.slots[i]).command = Command::Reset(reseed(row));
            }
            self.run_sync(&ids).map(|_| ())
        });
        self.ids = ids;
        result.map(|()| &self.out)
    }

    /// Steps every env with `actions` (N × A, row i for env i). Rows are in env order.
    ///
    /// Validation happens before anything moves: a wrong length, a NaN/Inf, an env that was
    /// never reset, or (autoreset disabled) an env whose episode ended, fails the whole call and
    /// leaves every env as it was.
    ///
    /// # Errors
    /// As above, plus [`Error::Internal`] naming an env that failed or panicked (it must then be
    /// reset; the others stepped normally).
    pub fn step(&mut self, actions: &[f32]) -> Result<&BatchOutput> {
        if self.in_flight_count > 0 {
            return Err(Error::FailedPrecondition(format!(
                "{} envs have async steps in flight; recv() them before a sync step",
                self.in_flight_count
            )));
        }
        self.check_actions(self.n, actions)?;
        let ids = std::mem::take(&mut self.all_ids);
        let checked = self.check_steppable(&ids);
        if checked.is_ok() {
            let a = self.spec.action.size();
            for (i, slot) in self.pool.shared.slots.iter().enumerate() {
                let mut s = lock(slot);
                s.action.copy_from_slice(&actions[i * a..(i + 1) * a]);
                s.command = Command::Step;
            }
        }
        let result = checked.and_then(|()| self.run_sync(&ids).map(|_| ()));
        self.all_ids = ids;
        result.map(|()| &self.out)
    }

    /// Starts steps for `env_ids` with `actions` (len(env_ids) × A) and returns at once.
    ///
    /// # Errors
    /// Bad ids or actions; an env already in flight; an env not steppable (see [`Batch::step`]).
    pub fn send(&mut self, env_ids: &[usize], actions: &[f32]) -> Result<()> {
        self.check_ids(env_ids)?;
        self.check_idle(env_ids)?;
        self.check_actions(env_ids.len(), actions)?;
        self.check_steppable(env_ids)?;
        let a = self.spec.action.size();
        for (r, &i) in env_ids.iter().enumerate() {
            let mut s = lock(&self.pool.shared.slots[i]);
            s.action.copy_from_slice(&actions[r * a..(r + 1) * a]);
            s.command = Command::Step;
            self.in_flight[i] = true;
        }
        self.in_flight_count += env_ids.len();
        self.pool.submit(env_ids.iter().copied());
        Ok(())
    }

    /// Waits for `batch_size` sent envs to finish and returns their rows, in completion order
    /// (see `env_ids`).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when fewer than `batch_size` steps are in flight (it would
    /// wait forever) or `batch_size` is 0.
    pub fn recv(&mut self, batch_size: usize) -> Result<&BatchOutput> {
        if batch_size == 0 || batch_size > self.in_flight_count {
            return Err(Error::InvalidArgument(format!(
                "recv({batch_size}) with {} steps in flight: batch_size must be in 1..={}",
                self.in_flight_count, self.in_flight_count
            )));
        }
        let mut ids = std::mem::take(&mut self.ids);
        ids.clear();
        let waited = self.pool.wait_completed(batch_size, |id| ids.push(id), self.interrupt.as_deref());
        if let Err(i) = waited {
            self.ids = ids;
            return Err(self.interrupted(i));
        }
        for &id in &ids {
            self.in_flight[id] = false;
        }
        self.in_flight_count -= batch_size;
        let result = self.gather_rows(&ids).map(|_| ());
        self.ids = ids;
        result.map(|()| &self.out)
    }
}
