//! The experiment layer: what the command line's training and evaluation commands do, as a
//! library — typed requests in, record files and figures out, progress told through callbacks.
//!
//! - [`session`]: one training session's lifecycle over a run folder (start, resume, train to
//!   the end with checkpoints and a learning curve), the [`session::Session`] contract both
//!   trainers meet (feature `torch`).
//! - [`schedule`]: training schedules, stages handed on as values, milestones evaluated through
//!   [`evaluate::evaluate`] (feature `torch`).
//! - [`evaluate`]: Monte Carlo evaluation of a policy per scenario and through a sweep
//!   ([`evaluate::EvalRequest`] → eval.json); [`policy`]: which policy acts.
//! - [`curves`]: a run's learning curve and a group of sessions' statistics and figures.
//! - [`behaviour`]: joint angles and forces of a trained policy (paper 002 §5.3; feature `torch`).
//! - [`records`]: the serde structs of every file these write (eval.json, schedule.json,
//!   sessions.json, curves.json, study.json, behaviour.json), with a format version.
//! - [`report`]: the one binning and mean ± std every report uses.
//! - [`stats`]: bootstrap intervals, permutation tests and sessions-to-decide, with which a
//!   study decides a difference between cells; [`compare`]: those statistics per cell and per
//!   pair of cells.
//!
//! It sits on top of the library: it uses [`crate::agent`], [`crate::batch`], [`crate::eval`]
//! and [`crate::plot`], and nothing below imports it. Its functions return `anyhow::Result`:
//! they read and write many files, and their errors carry which file and which stage as context
//! over the core's typed [`crate::Error`].

#[cfg(feature = "torch")]
pub mod behaviour;
pub mod compare;
pub mod curves;
pub mod evaluate;
pub mod policy;
pub mod records;
pub mod report;
#[cfg(feature = "torch")]
pub mod schedule;
#[cfg(feature = "torch")]
pub mod session;
pub mod stats;
