//! The `ferrogym` command line: one file per command.

pub mod check;
pub mod envs;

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
    /// List the registered envs with their observation/action specs and config fields.
    Envs(envs::EnvsArgs),
    /// Load an MJCF file; print its counts, memory per mjData and raw mj_step speed on K threads.
    Check(check::CheckArgs),
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Envs(args) => envs::run(args),
        Command::Check(args) => check::run(args),
    }
}
