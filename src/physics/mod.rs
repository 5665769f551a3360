//! Reusable physics pieces, unit-tested on their own: rotations (quaternions, rotation vectors)
//! and electromagnetic coils as point dipoles (field, gradient, force and torque on a magnet).

pub mod rotation;
