//! The two registry entries of the capsule env: `capsule-track` (v0) and `capsule-track-v1`,
//! each running its own version of [`CapsuleTrackEnv`].

use super::stomach::{FloorDesign, Stomach};
use super::{config, evaluation, CapsuleTrackConfig, CapsuleTrackEnv};
use crate::control::capsule_lp_mpc::{LpMpcPolicy, LpMpcSettings};
use crate::control::capsule_mpc::{MpcPolicy, MpcSettings};
use crate::envs::evaluation::BASELINE;
use crate::envs::EnvConfig;
use crate::envs::{parse_config, Controller, Env, EnvContext, EnvEntry};
use crate::eval::Actor;
use crate::{Error, Result};

/// Registry entry.
pub const ENTRY: EnvEntry = EnvEntry {
    id: "capsule-track",
    summary:
        "magnetic capsule endoscope steered by 9 coils over seeded stomach floors, tracking random poses (paper 000)",
    config_schema: CapsuleTrackConfig::schema,
    make: |ctx, config| make(ctx, 0, config),
    scenarios: &[BASELINE],
    metrics: Some(evaluation::make_metrics),
    controllers: &[
        Controller { name: "mpc", make: |config| mpc(0, config) },
        Controller { name: "lp-mpc", make: |config| lp_mpc(0, config) },
    ],
};

/// Registry entry of v1: the same env over [`config::v1_defaults`] (a client's fields replace
/// them).
pub const ENTRY_V1: EnvEntry = EnvEntry {
    id: "capsule-track-v1",
    summary:
        "capsule-track v1: gentle floors, rolling as cheap as sliding, paper-speed motions from the capsule's pose",
    config_schema: config::schema_v1,
    make: |ctx, config| make(ctx, 1, config),
    scenarios: &[BASELINE],
    metrics: Some(evaluation::make_metrics),
    controllers: &[
        Controller { name: "mpc", make: |config| mpc(1, config) },
        Controller { name: "lp-mpc", make: |config| lp_mpc(1, config) },
    ],
};

/// An env of `version` (0 or 1) from a client's config, v1's over its defaults.
fn make(ctx: &EnvContext, version: u32, config: &serde_json::Value) -> Result<Box<dyn Env>> {
    Ok(Box::new(CapsuleTrackEnv::new(ctx, config_for(version, config)?)?))
}

/// The config an env of `version` (0: `capsule-track`, 1: `capsule-track-v1`) runs for a
/// client's JSON config: v1's fields over its defaults ([`config::v1_defaults`]). Build a
/// [`CapsuleTrackEnv`] from this, not from [`parse_config`] alone, whose defaults are v0's.
///
/// # Errors
/// The fields' own errors, and a `version` the id does not run.
pub fn config_for(version: u32, config: &serde_json::Value) -> Result<CapsuleTrackConfig> {
    let config = if version == 1 { config::over_v1_defaults(config) } else { config.clone() };
    pin(version, &config)?;
    parse_config(IDS[version as usize], &config)
}

/// The model-predictive yardstick for envs of `version` with a client's `config`.
fn mpc(version: u32, config: &serde_json::Value) -> Result<Box<dyn Actor>> {
    let config = config_for(version, config)?;
    Ok(Box::new(MpcPolicy::new(&config, MpcSettings::default())?))
}

/// The receding-horizon controller on the tracking bound's programme for envs of `version`.
fn lp_mpc(version: u32, config: &serde_json::Value) -> Result<Box<dyn Actor>> {
    let config = config_for(version, config)?;
    Ok(Box::new(LpMpcPolicy::new(&config, LpMpcSettings::default())?))
}

/// The floor an env of `config` runs on.
///
/// # Errors
/// A glass box position out of range.
pub(super) fn floor(config: &CapsuleTrackConfig) -> Result<Stomach> {
    let id = config
        .stomach
        .at(config.box_position)
        .map_err(|message| Error::InvalidConfig { env: "capsule-track".into(), message })?;
    let design = FloorDesign {
        version: config.version,
        tissue: config.tissue_friction,
        glass_friction: config.glass_friction,
        fold_scale: config.fold_scale,
    };
    Ok(Stomach::generate_as(id, design))
}

/// The registry ids by version.
pub(super) const IDS: [&str; 2] = ["capsule-track", "capsule-track-v1"];

/// Ok when the client's config (JSON, before parsing) leaves `version` out or asks for the
/// one its registry id runs; else the error naming the id that runs the other.
fn pin(version: u32, config: &serde_json::Value) -> Result<()> {
    let Some(asked) = config.get("version").and_then(serde_json::Value::as_u64) else {
        return Ok(()); // absent, or not a number: parse_config names that
    };
    if asked == u64::from(version) {
        return Ok(());
    }
    let (id, other) = (IDS[version as usize], IDS.get(asked as usize).copied().unwrap_or("no env"));
    Err(Error::InvalidConfig {
        env: id.into(),
        message: format!("{id} runs version {version}; version {asked} is {other}"),
    })
}
