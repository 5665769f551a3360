//! Reusable controllers, unit-tested on their own: gravity compensation Ĝ(q) from the model's
//! masses and the current poses. (The servicer's feedback-linearised PD belongs to that env:
//! src/envs/servicer/control.rs.)

pub mod gravity;

pub use gravity::GravityCompensation;
