//! Domain randomisation as config: the `randomise` table every env accepts, what it may name,
//! and the wrapper env that draws it each episode.
//!
//! A config's `randomise` key maps `QUANTITY` (every element of that kind) or `QUANTITY:NAME`
//! (one named element) to a distribution:
//!
//! ```json
//! "randomise": {
//!   "body_mass:pole":  {"dist": "uniform", "low": 0.8, "high": 1.2},
//!   "geom_friction":   {"dist": "loguniform", "low": 0.5, "high": 2.0},
//!   "gravity:z":       {"dist": "normal", "mean": -9.81, "std": 0.1, "low": -10.5, "high": -9.0, "op": "set"},
//!   "obs_noise:qvel":  {"dist": "normal", "mean": 0.0, "std": 0.01},
//!   "action_delay":    {"dist": "uniform", "low": 0, "high": 2}
//! }
//! ```
//!
//! | quantity | elements (NAME) | what a draw changes | default op | valid values |
//! |---|---|---|---|---|
//! | `body_mass` | bodies with mass | mass (kg), and the principal inertia by the same ratio (same density and shape) | scale | > 0 |
//! | `body_inertia` | bodies with mass | principal inertia (kg·m²), all three by one factor | scale (only) | > 0 |
//! | `geom_friction` | geoms | sliding friction coefficient (torsional and rolling stay) | scale | ≥ 0 |
//! | `joint_damping` | joints | damping of each of the joint's dofs (N·s/m, N·m·s/rad) | scale | ≥ 0 |
//! | `joint_armature` | joints | armature inertia of each dof (kg, kg·m²) | scale | ≥ 0 |
//! | `joint_frictionloss` | joints | dry friction of each dof (N, N·m) | scale | ≥ 0 |
//! | `actuator_gain` | actuators | `gainprm[0]` (force per control: a motor's, a servo's kp); a servo's bias terms −kp/−kv follow it | scale | any |
//! | `gravity` | axes `x`, `y`, `z` | that component of gravity (m/s²) | scale | any |
//! | `timestep` | — | the physics timestep (s); the env step lasts `frame_skip` of them, so the control period changes with it (the spec's `control_period_s` is the nominal one) | scale | > 0 |
//! | `obs_noise` | the observation's fields | added to each element of the field, drawn afresh **every step**, then clipped to the observation's bounds | add (only) | any |
//! | `action_delay` | — | agent steps between an action and its effect (rounded to an integer; the episode's first action is applied until the delayed ones arrive) | set (only) | 0…100 |
//!
//! Ops: `scale` multiplies the model's own (nominal) value by the draw, `set` replaces it, `add`
//! adds the draw to it. Distributions: `uniform` (`low`, `high`), `loguniform` (`low`, `high`,
//! 0 < low), `normal` (`mean`, `std`, and optional `low`/`high` that clip the draw; quantities with
//! a bound need both clips). Every draw except `obs_noise` is made once per episode, at reset,
//! from the env's seeded RNG, in the table's key order (sorted) and element order (model order),
//! so a seed fixes them. Draws are applied to the env's own copy of its model (the first draw
//! copies the shared model), never to another env's. Each per-episode draw is reported as an info
//! field `randomise/QUANTITY:NAME` (the draw itself: a factor for `scale`, the value for `set`,
//! the offset for `add`), in the reset row and every step's; snapshots save and restore them.
//! What the env itself computes from the model (a controller's own model, a paper's constants)
//! keeps the nominal values: the randomisation is the world's, not the agent's knowledge.
//!
//! `dist.rs` holds the distributions and ops; `targets.rs` resolves the table against a model
//! and applies draws; `env.rs` the wrapper env.

mod dist;
mod env;
mod targets;

use std::collections::BTreeMap;

pub use dist::{Dist, Op};
pub use env::Randomised;
pub use targets::Plan;

use super::ConfigField;
use crate::{Error, Result};

/// The config key every env accepts for domain randomisation.
pub const CONFIG_KEY: &str = "randomise";

/// The most agent steps `action_delay` may draw.
pub const MAX_ACTION_DELAY: u32 = 100;

/// A quantity the `randomise` table may name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Quantity {
    /// Body mass (and inertia by the same ratio).
    BodyMass,
    /// Body principal inertia.
    BodyInertia,
    /// Geom sliding friction.
    GeomFriction,
    /// Joint damping.
    JointDamping,
    /// Joint armature.
    JointArmature,
    /// Joint friction loss.
    JointFrictionloss,
    /// Actuator gain.
    ActuatorGain,
    /// A gravity component.
    Gravity,
    /// The physics timestep.
    Timestep,
    /// Additive observation noise, drawn every step.
    ObsNoise,
    /// Action delay in agent steps.
    ActionDelay,
}

impl Quantity {
    /// Every quantity, in table order.
    pub const ALL: [Quantity; 11] = [
        Quantity::BodyMass,
        Quantity::BodyInertia,
        Quantity::GeomFriction,
        Quantity::JointDamping,
        Quantity::JointArmature,
        Quantity::JointFrictionloss,
        Quantity::ActuatorGain,
        Quantity::Gravity,
        Quantity::Timestep,
        Quantity::ObsNoise,
        Quantity::ActionDelay,
    ];

    /// The name the table uses.
    pub fn name(self) -> &'static str {
        match self {
            Quantity::BodyMass => "body_mass",
            Quantity::BodyInertia => "body_inertia",
            Quantity::GeomFriction => "geom_friction",
            Quantity::JointDamping => "joint_damping",
            Quantity::JointArmature => "joint_armature",
            Quantity::JointFrictionloss => "joint_frictionloss",
            Quantity::ActuatorGain => "actuator_gain",
            Quantity::Gravity => "gravity",
            Quantity::Timestep => "timestep",
            Quantity::ObsNoise => "obs_noise",
            Quantity::ActionDelay => "action_delay",
        }
    }

    /// The op an entry gets when it names none.
    pub fn default_op(self) -> Op {
        match self {
            Quantity::ObsNoise => Op::Add,
            Quantity::ActionDelay => Op::Set,
            _ => Op::Scale,
        }
    }

    /// The only op this quantity takes, where it takes one only.
    fn only_op(self) -> Option<Op> {
        match self {
            Quantity::BodyInertia => Some(Op::Scale),
            Quantity::ObsNoise => Some(Op::Add),
            Quantity::ActionDelay => Some(Op::Set),
            _ => None,
        }
    }

    /// The values the quantity may take: `(lowest, lowest allowed itself)`; None when any
    /// finite value is allowed.
    fn lower_bound(self) -> Option<(f64, bool)> {
        match self {
            Quantity::BodyMass | Quantity::BodyInertia | Quantity::Timestep => Some((0.0, false)),
            Quantity::GeomFriction
            | Quantity::JointDamping
            | Quantity::JointArmature
            | Quantity::JointFrictionloss
            | Quantity::ActionDelay => Some((0.0, true)),
            Quantity::ActuatorGain | Quantity::Gravity | Quantity::ObsNoise => None,
        }
    }

    /// What the quantity is called in error messages ("a mass", "a friction coefficient").
    fn what(self) -> &'static str {
        match self {
            Quantity::BodyMass => "a body's mass",
            Quantity::BodyInertia => "a body's inertia",
            Quantity::GeomFriction => "a friction coefficient",
            Quantity::JointDamping => "a joint's damping",
            Quantity::JointArmature => "a joint's armature",
            Quantity::JointFrictionloss => "a joint's friction loss",
            Quantity::ActuatorGain => "an actuator gain",
            Quantity::Gravity => "gravity",
            Quantity::Timestep => "the timestep",
            Quantity::ObsNoise => "observation noise",
            Quantity::ActionDelay => "an action delay",
        }
    }
}

/// One checked entry of the table: what it names and how it draws.
#[derive(Clone, Debug, PartialEq)]
pub struct Entry {
    /// The key as written, e.g. "body_mass:pole".
    pub key: String,
    /// The quantity.
    pub quantity: Quantity,
    /// The element named after the colon; None for every element.
    pub target: Option<String>,
    /// The distribution of the draws.
    pub dist: Dist,
    /// How a draw combines with the model's value.
    pub op: Op,
}

/// A parsed `randomise` table, in key order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RandomiseSpec {
    /// The entries, sorted by key.
    pub entries: Vec<Entry>,
}

fn config_error(env: &str, message: String) -> Error {
    Error::InvalidConfig { env: env.into(), message: format!("{CONFIG_KEY}: {message}") }
}

impl RandomiseSpec {
    /// Parses the table (a JSON map of key to distribution); checks the keys, the
    /// distributions and the ops, but not the names (that needs the model: [`Plan::new`]).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming the key and the problem.
    pub fn parse(env: &str, value: &serde_json::Value) -> Result<RandomiseSpec> {
        let serde_json::Value::Object(map) = value else {
            return Err(config_error(env, format!("must be a map of QUANTITY[:NAME] to a distribution, got {value}")));
        };
        let sorted: BTreeMap<&String, &serde_json::Value> = map.iter().collect();
        let mut entries = Vec::new();
        for (key, v) in sorted {
            let (qname, target) = match key.split_once(':') {
                Some((q, t)) => (q, Some(t.to_string())),
                None => (key.as_str(), None),
            };
            let quantity = Quantity::ALL.into_iter().find(|q| q.name() == qname).ok_or_else(|| {
                let known: Vec<&str> = Quantity::ALL.iter().map(|q| q.name()).collect();
                config_error(env, format!("unknown quantity {qname:?} in key {key:?}; known: {}", known.join(", ")))
            })?;
            if target.as_deref() == Some("") {
                return Err(config_error(env, format!("key {key:?} names no element after the colon")));
            }
            if target.is_some() && matches!(quantity, Quantity::Timestep | Quantity::ActionDelay) {
                return Err(config_error(env, format!("{qname} has no elements to name (key {key:?})")));
            }
            let (dist, op) = Dist::parse(v).map_err(|m| config_error(env, format!("{key}: {m}")))?;
            let op = op.unwrap_or(quantity.default_op());
            if let Some(only) = quantity.only_op() {
                if op != only {
                    return Err(config_error(
                        env,
                        format!("{key}: {qname} takes op {:?} only, got {:?}", only.name(), op.name()),
                    ));
                }
            }
            entries.push(Entry { key: key.clone(), quantity, target, dist, op });
        }
        Ok(RandomiseSpec { entries })
    }

    /// True when the table draws nothing.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The table as canonical JSON (every entry with its op), as configs report it.
    pub fn to_json(&self) -> serde_json::Value {
        let map = self.entries.iter().map(|e| (e.key.clone(), e.dist.to_json(e.op))).collect();
        serde_json::Value::Object(map)
    }
}

/// Splits a config into the env's own keys and its `randomise` table.
///
/// # Errors
/// A malformed table ([`RandomiseSpec::parse`]).
pub fn split_config(env: &str, config: &serde_json::Value) -> Result<(serde_json::Value, RandomiseSpec)> {
    let serde_json::Value::Object(map) = config else { return Ok((config.clone(), RandomiseSpec::default())) };
    let Some(table) = map.get(CONFIG_KEY) else { return Ok((config.clone(), RandomiseSpec::default())) };
    let spec = RandomiseSpec::parse(env, table)?;
    let mut own = map.clone();
    own.remove(CONFIG_KEY);
    Ok((serde_json::Value::Object(own), spec))
}

/// The `randomise` field as env listings show it (every env has it).
pub fn config_field() -> ConfigField {
    let quantities: Vec<&str> = Quantity::ALL.iter().map(|q| q.name()).collect();
    ConfigField {
        name: CONFIG_KEY,
        type_name: "map",
        default: serde_json::json!({}),
        unit: "table",
        doc: format!(
            "Domain randomisation: QUANTITY or QUANTITY:NAME → {{dist: uniform|loguniform|normal, low, high, \
             mean, std, op: scale|set|add}}, drawn per episode from the env's RNG (obs_noise per step). \
             Quantities: {}. Default: {{}} (nothing drawn).",
            quantities.join(", ")
        ),
        choices: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn keys_are_sorted_and_ops_default_per_quantity() {
        let spec = RandomiseSpec::parse(
            "mjcf",
            &json!({"timestep": {"dist": "uniform", "low": 0.9, "high": 1.1},
                    "action_delay": {"dist": "uniform", "low": 0, "high": 2}}),
        )
        .unwrap();
        let keys: Vec<&str> = spec.entries.iter().map(|e| e.key.as_str()).collect();
        assert_eq!(keys, ["action_delay", "timestep"]);
        assert_eq!(spec.entries[0].op, Op::Set);
        assert_eq!(spec.entries[1].op, Op::Scale);
        assert_eq!(spec.to_json()["timestep"]["op"], "scale");
    }

    #[test]
    fn bad_tables_name_the_problem() {
        let err = |v: serde_json::Value| RandomiseSpec::parse("mjcf", &v).unwrap_err().to_string();
        assert!(err(json!({"body_mas": {"dist": "uniform", "low": 1, "high": 2}}))
            .contains("unknown quantity \"body_mas\""));
        assert!(err(json!({"timestep:x": {"dist": "uniform", "low": 1, "high": 2}})).contains("no elements"));
        assert!(err(json!({"body_mass": {"dist": "uniform", "low": 2, "high": 1}})).contains("above high"));
        assert!(err(json!({"obs_noise": {"dist": "normal", "mean": 0, "std": 0.1, "op": "scale"}}))
            .contains("op \"add\" only"));
        assert!(err(json!({"body_mass": {"dist": "cauchy"}})).contains("unknown variant"));
        assert!(err(json!([1, 2])).contains("must be a map"));
    }
}
