//! One env of a batch with its RNG, its pending command, its own result row and the autoreset
//! rule. Slots are stepped by the worker pool; results are gathered into the batch's contiguous
//! buffers afterwards.

use super::AutoresetMode;
use crate::envs::{EndReason, Env};
use crate::rng::{seeded_rng, EnvRng};

/// Where a slot's episode stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Phase {
    /// Never reset: stepping is an error.
    Fresh,
    /// In an episode.
    Running,
    /// The last step ended the episode; in next-step mode the next step resets.
    Ended,
    /// An env call failed or panicked; only a reset brings it back.
    Broken,
}

/// How a reset treats the slot's RNG.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Reseed {
    /// Keep drawing from the env's own stream.
    Continue,
    /// A batch-wide seed: env i is seeded with `seed + i`.
    Offset(u64),
    /// Exactly this seed, whatever the env's index.
    Exact(u64),
}

/// What the worker should do with the slot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Command {
    Step,
    Reset(Reseed),
}

pub(super) struct Slot {
    pub env: Box<dyn Env>,
    pub rng: EnvRng,
    pub index: u64,
    pub mode: AutoresetMode,
    pub phase: Phase,
    pub command: Command,
    pub action: Vec<f32>,
    // The result row of the last command.
    pub obs: Vec<f32>,
    pub info: Vec<f32>,
    pub final_obs: Vec<f32>,
    pub final_info: Vec<f32>,
    /// The image of the row (empty unless the env observes pixels), and the finished episode's.
    pub pixels: Vec<u8>,
    pub final_pixels: Vec<u8>,
    pub reward: f32,
    pub terminated: bool,
    pub truncated: bool,
    pub has_final: bool,
    pub is_first: bool,
    pub end: Option<EndReason>,
    pub episode_return: f64,
    pub episode_length: u32,
    pub reported_return: f64,
    pub reported_length: u32,
    pub final_return: f64,
    pub final_length: u32,
    pub error: Option<String>,
}

impl Slot {
    pub fn new(env: Box<dyn Env>, index: usize, mode: AutoresetMode) -> Slot {
        let spec = env.spec();
        let (o, a, k) = (spec.observation.size(), spec.action.size(), spec.info.len());
        let p = spec.pixels.as_ref().map_or(0, |p| p.size());
        Slot {
            env,
            rng: seeded_rng(index as u64),
            index: index as u64,
            mode,
            phase: Phase::Fresh,
            command: Command::Step,
            action: vec![0.0; a],
            obs: vec![0.0; o],
            info: vec![0.0; k],
            final_obs: vec![0.0; o],
            final_info: vec![0.0; k],
            pixels: vec![0; p],
            final_pixels: vec![0; p],
            reward: 0.0,
            terminated: false,
            truncated: false,
            has_final: false,
            is_first: false,
            end: None,
            episode_return: 0.0,
            episode_length: 0,
            reported_return: 0.0,
            reported_length: 0,
            final_return: 0.0,
            final_length: 0,
            error: None,
        }
    }

    fn clear_row(&mut self) {
        self.reward = 0.0;
        self.terminated = false;
        self.truncated = false;
        self.has_final = false;
        self.end = None;
        self.error = None;
    }

    /// Copies the env's image of this command into the row (nothing for state-only envs).
    pub fn grab_pixels(&mut self) {
        if let Some(p) = self.env.pixels() {
            self.pixels.copy_from_slice(p);
        }
    }

    fn reset_env(&mut self, reseed: Reseed) {
        match reseed {
            Reseed::Continue => {}
            Reseed::Offset(seed) => self.rng = seeded_rng(seed.wrapping_add(self.index)),
            Reseed::Exact(seed) => self.rng = seeded_rng(seed),
        }
        self.episode_return = 0.0;
        self.episode_length = 0;
        match self.env.reset(&mut self.rng, &mut self.obs, &mut self.info) {
            Ok(()) => {
                self.phase = Phase::Running;
                self.grab_pixels();
            }
            Err(e) => {
                self.phase = Phase::Broken;
                self.error = Some(format!("env {} failed to reset: {e}", self.index));
            }
        }
    }

    /// Runs the pending command. Never panics out (the pool catches panics around it).
    pub fn run(&mut self) {
        self.clear_row();
        self.is_first = false;
        match self.command {
            Command::Reset(reseed) => {
                self.reset_env(reseed);
                self.is_first = true;
            }
            Command::Step if self.phase == Phase::Ended && self.mode == AutoresetMode::NextStep => {
                // Gymnasium's next-step autoreset: this action is consumed by the reset.
                self.reset_env(Reseed::Continue);
                self.is_first = true;
            }
            Command::Step => self.step_env(),
        }
        self.reported_return = self.episode_return;
        self.reported_length = self.episode_length;
        if self.has_final {
            // Same-step autoreset reset the counters already; report the finished episode.
            self.reported_return = self.final_return;
            self.reported_length = self.final_length;
        }
    }

    fn step_env(&mut self) {
        let outcome = match self.env.step(&self.action, &mut self.rng, &mut self.obs, &mut self.info) {
            Ok(o) => o,
            Err(e) => {
                self.phase = Phase::Broken;
                self.error = Some(format!("env {} failed to step: {e}", self.index));
                return;
            }
        };
        self.grab_pixels();
        self.reward = outcome.reward;
        self.terminated = outcome.terminated;
        self.truncated = outcome.truncated;
        self.end = outcome.end;
        self.episode_return += f64::from(outcome.reward);
        self.episode_length += 1;
        if outcome.terminated || outcome.truncated {
            self.phase = Phase::Ended;
            if self.mode == AutoresetMode::SameStep {
                self.final_obs.copy_from_slice(&self.obs);
                self.final_info.copy_from_slice(&self.info);
                self.final_pixels.copy_from_slice(&self.pixels);
                self.final_return = self.episode_return;
                self.final_length = self.episode_length;
                // As Gymnasium's same-step autoreset: obs and info are the new episode's first,
                // final_obs and final_info the finished episode's last.
                self.reset_env(Reseed::Continue);
                self.has_final = true;
                // The row's obs starts the next episode.
                self.is_first = true;
            }
        }
    }
}
