//! Reusable controllers, unit-tested on their own: gravity compensation (and, for later envs,
//! feedback-linearised PD).

pub mod gravity;

pub use gravity::GravityCompensation;
