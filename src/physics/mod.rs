//! Reusable physics pieces, unit-tested on their own: rotations (quaternions, rotation vectors).

pub mod rotation;
