//! The `ferrogym` command line: one file per command.
//!
//! Configs mean the same in every command: `--env-config FILE` (TOML, or JSON by extension) and
//! `--set KEY=VALUE` give the env's config wherever an env is built (rollout, eval, bench, train);
//! `--train-config FILE` (TOML) and `--hp KEY=VALUE` give the trainer's (train).

#[cfg(feature = "torch")]
pub mod behaviour;
pub mod bench;
pub mod check;
pub mod common;
#[cfg(feature = "torch")]
pub mod curves;
pub mod envs;
pub mod eval;
pub mod frame;
pub mod libraries;
pub mod rollout;
pub mod serve;
#[cfg(feature = "torch")]
pub mod study;
pub mod track;
#[cfg(feature = "torch")]
pub mod train;

use clap::{Parser, Subcommand};

/// ferrogym — a MuJoCo 2.2.2 simulation server for robot reinforcement learning.
#[derive(Parser, Debug)]
#[command(name = "ferrogym", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Serve envs over gRPC (loopback by default; health and reflection services included).
    Serve(serve::ServeArgs),
    /// List the registered envs with their observation/action specs and config fields.
    Envs(envs::EnvsArgs),
    /// Load an MJCF file; print its counts, memory per mjData and raw mj_step speed on K threads.
    Check(check::CheckArgs),
    /// Run a batch headless with a zero or random policy and write everything to an .npz file.
    Rollout(rollout::RolloutArgs),
    /// Monte Carlo evaluation of a policy: returns, success rates per scenario, figures.
    Eval(eval::EvalArgs),
    /// Env steps/s of a batch beside raw mj_step on the same model and threads (the limit).
    Bench(bench::BenchArgs),
    /// Render an env headlessly to a PNG (any camera, any size); --bench times frames/s.
    Frame(frame::FrameArgs),
    /// Steer capsule-track along a user-defined path (a file of timed poses) and plot it (paper 000 Figs 8–9).
    Track(track::TrackArgs),
    /// Train a policy (PPO, A2C, ACKTR, TRPO, DDPG, TD3 or SAC on libtorch) against the in-process batch engine.
    #[cfg(feature = "torch")]
    Train(train::TrainArgs),
    /// Plot training sessions side by side: mean ± std of episodic reward, cumulative regret.
    #[cfg(feature = "torch")]
    Curves(curves::CurvesArgs),
    /// Train a grid of env settings × learner settings × seeds (resumable) and plot it (paper 002's Figs 3–4).
    #[cfg(feature = "torch")]
    Study(study::StudyArgs),
    /// Behaviour of a trained session (paper 002 §5.3): joint-angle and torque histograms per joint.
    #[cfg(feature = "torch")]
    Behaviour(behaviour::BehaviourArgs),
    /// Internal: compiles one model for the server, in a process of its own under memory and time
    /// limits (reads its request on stdin; see ferrogym::mujoco::sandbox).
    #[command(hide = true)]
    CompileModel,
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Serve(args) => serve::run(args),
        Command::Envs(args) => envs::run(args),
        Command::Check(args) => check::run(args),
        Command::Rollout(args) => rollout::run(args),
        Command::Bench(args) => bench::run(args),
        Command::Frame(args) => frame::run(args),
        Command::Track(args) => track::run(args),
        Command::Eval(args) => eval::run(args),
        #[cfg(feature = "torch")]
        Command::Train(args) => train::run(args),
        #[cfg(feature = "torch")]
        Command::Curves(args) => curves::run(args),
        #[cfg(feature = "torch")]
        Command::Study(args) => study::run(args),
        #[cfg(feature = "torch")]
        Command::Behaviour(args) => behaviour::run(args),
        Command::CompileModel => ferrogym::mujoco::sandbox::child_main(),
    }
}
