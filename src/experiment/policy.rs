//! Which policy acts in an evaluation, a rollout or a recording: zero, random, one of the env's
//! model-based controllers, or a trained run's, and the [`Actor`] it becomes.

use std::path::{Path, PathBuf};

use crate::envs::EnvSpec;
use crate::eval::{Actor, RandomActor, ZeroActor};
use crate::{Error, Result};

/// A policy by name: `zero`, `random`, `mpc`, `lp-mpc`, or a training run folder (`./mpc` for a
/// folder of that name).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PolicyChoice {
    /// All zeros.
    Zero,
    /// Uniform within the action bounds.
    Random,
    /// The env's model-based controller (capsule-track's model-predictive yardstick).
    Mpc,
    /// The env's receding-horizon controller on a linear programme (capsule-track's).
    LpMpc,
    /// The trained policy of a run folder (`ferrogym train --out RUN`).
    Run(PathBuf),
}

impl std::str::FromStr for PolicyChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "zero" => PolicyChoice::Zero,
            "random" => PolicyChoice::Random,
            "mpc" => PolicyChoice::Mpc,
            "lp-mpc" => PolicyChoice::LpMpc,
            path => PolicyChoice::Run(PathBuf::from(path)),
        })
    }
}

impl PolicyChoice {
    /// The policy a command evaluates: `given` (--policy), else the run folder `run` the env came
    /// from, else zero.
    pub fn or_run(given: Option<PolicyChoice>, run: Option<&Path>) -> PolicyChoice {
        given.or(run.map(|r| PolicyChoice::Run(r.to_path_buf()))).unwrap_or(PolicyChoice::Zero)
    }

    /// The name reports and figure titles give it: zero, random, mpc, lp-mpc, or the run
    /// folder's path.
    pub fn name(&self) -> String {
        match self {
            PolicyChoice::Zero => "zero".to_string(),
            PolicyChoice::Random => "random".to_string(),
            PolicyChoice::Mpc => "mpc".to_string(),
            PolicyChoice::LpMpc => "lp-mpc".to_string(),
            PolicyChoice::Run(p) => p.display().to_string(),
        }
    }
}

/// Builds the actor for a policy choice on envs with `spec` and JSON `config` (`seed` seeds the
/// random one).
///
/// # Errors
/// `mpc` or `lp-mpc` on an env without that controller, or with a config it refuses; the run's
/// policy files cannot be read, or it was trained on another env or observation size; a run
/// named in a build without the `torch` feature.
pub fn make_actor(
    choice: &PolicyChoice,
    spec: &EnvSpec,
    config: &serde_json::Value,
    seed: u64,
) -> Result<Box<dyn Actor>> {
    match choice {
        PolicyChoice::Zero => Ok(Box::new(ZeroActor)),
        PolicyChoice::Random => Ok(Box::new(RandomActor::new(spec, seed))),
        PolicyChoice::Mpc | PolicyChoice::LpMpc => {
            let name = choice.name();
            let entry = crate::envs::lookup(&spec.id)?;
            let controller = entry.controllers.iter().find(|c| c.name == name).ok_or_else(|| {
                let with: Vec<&str> = crate::envs::registry()
                    .iter()
                    .filter(|e| e.controllers.iter().any(|c| c.name == name))
                    .map(|e| e.id)
                    .collect();
                Error::InvalidArgument(format!(
                    "{} has no model-based controller `{name}`; `--policy {name}` is offered by {}",
                    spec.id,
                    with.join(", ")
                ))
            })?;
            // The controller knows the nominal model: a randomisation table is the world's.
            (controller.make)(&crate::envs::split_common_config(&spec.id, config)?.own)
        }
        #[cfg(feature = "torch")]
        PolicyChoice::Run(dir) => {
            let (policy, info) = crate::agent::policy::TrainedPolicy::load(dir)?;
            if info.env != spec.id || policy.obs_dim() != spec.observation.size() {
                return Err(Error::InvalidArgument(format!(
                    "the policy in {} was trained on {} with {} observations; this env is {} with {}",
                    dir.display(),
                    info.env,
                    policy.obs_dim(),
                    spec.id,
                    spec.observation.size()
                )));
            }
            Ok(Box::new(policy))
        }
        #[cfg(not(feature = "torch"))]
        PolicyChoice::Run(dir) => Err(Error::InvalidArgument(format!(
            "{} is a trained policy, but this ferrogym was built without the `torch` feature",
            dir.display()
        ))),
    }
}
