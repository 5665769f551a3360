//! ferrogym — a MuJoCo 2.2.2 simulation server for robot reinforcement learning.
//!
//! Layers, bottom up (each imports only from the layers below it):
//! - [`mujoco`]: the only `unsafe` in the crate (`#![deny(unsafe_code)]` everywhere else): safe
//!   bindings over libmujoco — [`mujoco::Model`], [`mujoco::Data`], typed ids, warnings.
//! - [`rng`], [`physics`] (generic rotations), [`control`] (gravity compensation): plain
//!   building blocks, unit-tested on their own.
//! - [`envs`]: the environment contract ([`envs::Env`], specs, typed configs), the registry, and
//!   one file or folder per environment (mjcf, panda-reach, servicer-sync, capsule-track).
//! - [`batch`]: N envs of one id on a worker pool with contiguous buffers, seeding and autoreset.
//! - [`eval`] (Monte Carlo evaluation), [`agent`] (the libtorch trainer), [`server`] (gRPC):
//!   clients of the batch engine. [`npz`] and [`plot`] write rollouts and figures; [`frames`]
//!   renders a batch's envs (through [`mujoco::render`]) and [`video`] writes MP4 files;
//!   [`json_f64`] reads back the NaNs JSON writes as null; [`figure`] describes figures as data
//!   (what envs' metrics ask [`plot`] to draw).
//! - [`experiment`]: training sessions, schedules, evaluations, curves and their record files —
//!   the commands' work as a library, on top of everything else.
//!
//! The binary `ferrogym` (src/main.rs, src/cli/) puts a command line on top.
#![warn(missing_docs)]
#![deny(unsafe_code)]
#![deny(unsafe_op_in_unsafe_fn)]

pub mod agent;
pub mod assets;
pub mod batch;
pub mod control;
pub mod envs;
mod error;
pub mod eval;
pub mod experiment;
pub mod figure;
pub mod files;
pub mod frames;
pub mod json_f64;
pub mod mujoco;
pub mod npz;
pub mod physics;
pub mod plot;
pub mod proto;
pub mod rng;
pub mod server;
pub mod sysinfo;
pub mod video;

pub use error::{Error, Result};
