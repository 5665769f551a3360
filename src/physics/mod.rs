//! Generic physics helpers shared by several envs, unit-tested on their own: rotations
//! (quaternions, rotation vectors, frames) on nalgebra. Env-specific physics lives with its env
//! (the capsule's coils, Hall sensors and stomachs in src/envs/capsule_track/).

pub mod rotation;
