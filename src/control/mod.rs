//! Reusable controllers, unit-tested on their own: gravity compensation Ĝ(q) from the model's
//! masses and the current poses; capsule-track's model-predictive yardstick (`--policy mpc`)
//! and the box-constrained least squares it solves; a receding-horizon controller on the
//! tracking bound's linear programme (`--policy lp-mpc`) and the sparse solver it builds on;
//! a shooting planner over the env's own physics, tried beside them. (The servicer's feedback-linearised PD belongs to that env:
//! src/envs/servicer/control.rs.)

pub mod capsule_lp_mpc;
pub mod capsule_mpc;
pub mod capsule_shooting;
pub mod gravity;
pub mod qp;
pub mod sparse_qp;

pub use gravity::GravityCompensation;
