//! The in-process trainer: PPO, A2C, ACKTR, TRPO, DDPG, TD3 and SAC on libtorch (the `tch`
//! crate), fed by the batch engine.
//!
//! Plain Rust:
//! - [`config`]: hyperparameters (TOML), documented defaults per algorithm; `--hp` overrides.
//! - [`presets`]: named trainer configs shipped in presets/ (`--preset`), with their sources.
//! - [`gae`], [`normalize`]: advantage estimation and running normalisation.
//! - [`timings`]: where a run's wall time goes (simulation, acting, learning, other).
//! - [`run_dir`]: a run folder and all its files (run.json, metrics.csv, episodes.csv, the
//!   TensorBoard event file, checkpoint, summary, policy files).
//! - [`replay`]: the off-policy learners' replay buffer (a preallocated ring, uniform sampling;
//!   truncation bootstraps, termination does not).
//!
//! On libtorch (feature `torch`):
//! - `net`, `loss`: the Gaussian actor-critic and the two losses.
//! - `rollout`: the rollout storage, collected from the batch and bootstrapped (GAE).
//! - `learner`: the networks' optimiser and one update from a rollout.
//! - `kfac`: Kronecker-factored approximate curvature (factors, running averages, damped
//!   eigen-inverse, trust-region scaling, momentum), as Stable-Baselines' KfacOptimizer.
//! - `acktr`: ACKTR's update (A2C's loss, the joint Fisher loss, one K-FAC step).
//! - `trpo`: trust region policy optimisation's update (SB3-contrib's): conjugate gradient on
//!   Fisher-vector products, a backtracking line search under the KL bound, the value function
//!   fitted apart by its own Adam.
//! - `lifecycle`: what both trainers share ([`lifecycle::RunLife`]): the run folder, batch,
//!   counters, episode statistics and time split; seeding, resuming, closing an iteration, the
//!   common part of a checkpoint.
//! - `trainer`: the on-policy training loop over a run folder, with atomic checkpoints.
//! - `policy`: a trained policy loaded from a run folder, for evaluation and replay.
//! - `sac_net`: soft actor-critic's networks (tanh-squashed Gaussian actor, twin Q critics) and
//!   the soft update of target networks.
//! - `sac`: soft actor-critic's update step (twin critics with soft-updated targets, learned
//!   temperature) on minibatches from `replay`.
//! - `td3_net`: DDPG's and TD3's networks (deterministic actor, one or twin Q critics).
//! - `td3`: DDPG's and TD3's update step (TD3's clipped double Q and target policy smoothing,
//!   delayed actor steps, soft-updated targets) on minibatches from `replay`.
//! - `offpolicy_learner`: SAC or DDPG/TD3 behind one face (act, update, checkpointed networks,
//!   the loss columns of metrics.csv).
//! - `offpolicy`: the off-policy training loop (`--algo ddpg|td3|sac`) over a run folder: random
//!   actions until `learning_starts`, replay from the batch, updates at the configured ratio.
//!
//! Imports go one way: trainer → learner → (acktr → kfac, trpo, rollout) → (net, normalize, gae,
//! run_dir) → config; policy → (net, sac_net, td3_net, run_dir); sac → (sac_net, replay, net);
//! td3 → (td3_net → sac_net, sac's minibatch, net); offpolicy → (offpolicy_learner → (sac, td3),
//! replay, run_dir, lifecycle); trainer → lifecycle.

#[cfg(feature = "torch")]
pub mod acktr;
pub mod config;
pub mod gae;
#[cfg(feature = "torch")]
pub mod kfac;
#[cfg(feature = "torch")]
pub mod learner;
#[cfg(feature = "torch")]
pub mod lifecycle;
#[cfg(feature = "torch")]
pub mod loss;
#[cfg(feature = "torch")]
pub mod net;
pub mod normalize;
#[cfg(feature = "torch")]
pub mod offpolicy;
#[cfg(feature = "torch")]
pub mod offpolicy_learner;
#[cfg(feature = "torch")]
pub mod policy;
pub mod presets;
pub mod replay;
#[cfg(feature = "torch")]
pub mod rollout;
pub mod run_dir;
#[cfg(feature = "torch")]
pub mod sac;
#[cfg(feature = "torch")]
pub mod sac_net;
#[cfg(feature = "torch")]
pub mod td3;
#[cfg(feature = "torch")]
pub mod td3_net;
pub mod timings;
#[cfg(feature = "torch")]
pub mod trainer;
#[cfg(feature = "torch")]
pub mod trpo;

pub use config::{Activation, Algo, TrainConfig};
pub use run_dir::{RunDir, RunInfo};
