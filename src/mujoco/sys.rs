//! Raw bindgen output for MuJoCo 2.2.2 (see build.rs). Private to `crate::mujoco`: nothing outside
//! the safe layer touches these items.
#![allow(
    non_upper_case_globals,
    non_camel_case_types,
    non_snake_case,
    dead_code,
    unused_imports,
    missing_docs,
    clippy::all,
    unsafe_op_in_unsafe_fn
)]

include!(concat!(env!("OUT_DIR"), "/mujoco_sys.rs"));
