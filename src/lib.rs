//! ferrogym — a MuJoCo 2.2.2 simulation server for robot reinforcement learning.
//!
//! Layers, bottom up: [`mujoco`] (the only `unsafe`: safe bindings over libmujoco), [`envs`] (the
//! environment contract, the registry and one file per environment). The binary `ferrogym`
//! (src/main.rs, src/cli/) puts a command line on top.
#![warn(missing_docs)]
#![deny(unsafe_op_in_unsafe_fn)]

pub mod agent;
pub mod assets;
pub mod batch;
pub mod control;
pub mod envs;
pub mod eval;
mod error;
pub mod mujoco;
pub mod npz;
pub mod physics;
pub mod plot;
pub mod proto;
pub mod rng;
pub mod server;
pub mod sysinfo;

pub use error::{Error, Result};
