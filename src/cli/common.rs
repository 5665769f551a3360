//! Arguments shared by the commands that build envs: which env, its config, the models folder.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use ferrogym::batch::{AutoresetMode, Batch, BatchOptions};
use ferrogym::envs::EnvContext;

/// Which env to build and how.
#[derive(Args, Debug, Clone)]
pub struct EnvArgs {
    /// Registered env id (see `ferrogym envs`), e.g. panda-reach or mjcf.
    pub env: String,
    /// Config file (TOML, or JSON when it ends in .json) with the env's config fields.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// A config field as KEY=VALUE (VALUE parsed as JSON, else taken as a string); repeatable,
    /// applied after --config. Example: --set task=task2 --set gravity_compensation=false
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Models directory the `mjcf` env may load from.
    #[arg(long, default_value = "models")]
    pub models_dir: PathBuf,
    /// Number of envs in the batch.
    #[arg(long, default_value_t = 16)]
    pub num_envs: usize,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// Reads a config file (TOML or JSON) into a JSON value.
pub fn read_config_file(path: &Path) -> anyhow::Result<serde_json::Value> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    if path.extension().is_some_and(|e| e == "json") {
        return serde_json::from_str(&text).with_context(|| format!("parsing {} as JSON", path.display()));
    }
    let value: toml::Value = toml::from_str(&text).with_context(|| format!("parsing {} as TOML", path.display()))?;
    Ok(serde_json::to_value(value)?)
}

impl EnvArgs {
    /// The env config: the file's fields, then each --set.
    pub fn config_value(&self) -> anyhow::Result<serde_json::Value> {
        let mut value = match &self.config {
            Some(path) => read_config_file(path)?,
            None => serde_json::json!({}),
        };
        let map = value
            .as_object_mut()
            .ok_or_else(|| anyhow::anyhow!("the config file must hold a table of fields"))?;
        for kv in &self.set {
            let (k, v) = kv
                .split_once('=')
                .ok_or_else(|| anyhow::anyhow!("--set expects KEY=VALUE, got {kv:?}"))?;
            let v = serde_json::from_str(v).unwrap_or_else(|_| serde_json::Value::String(v.to_string()));
            map.insert(k.to_string(), v);
        }
        Ok(value)
    }

    /// Builds the batch.
    pub fn batch(&self, autoreset: AutoresetMode) -> anyhow::Result<Batch> {
        let ctx = EnvContext::new(&self.models_dir);
        let options = BatchOptions { threads: self.threads, autoreset };
        Ok(Batch::new(&ctx, &self.env, &self.config_value()?, self.num_envs, options)?)
    }
}

/// A config (a JSON table) as `--set KEY=VALUE` entries (values in JSON, as `--set` parses them).
pub fn config_as_sets(config: &serde_json::Value) -> Vec<String> {
    config.as_object().map(|m| m.iter().map(|(k, v)| format!("{k}={v}")).collect()).unwrap_or_default()
}

/// A policy named on the command line: `zero`, `random`, or a training run folder.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PolicyChoice {
    /// All zeros.
    Zero,
    /// Uniform within the action bounds.
    Random,
    /// The trained policy of a run folder (`ferrogym train --out RUN`).
    Run(PathBuf),
}

impl std::str::FromStr for PolicyChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "zero" => PolicyChoice::Zero,
            "random" => PolicyChoice::Random,
            path => PolicyChoice::Run(PathBuf::from(path)),
        })
    }
}

/// True when `path` is a training run folder.
pub fn is_run_dir(path: &Path) -> bool {
    path.join("run.json").is_file()
}

impl EnvArgs {
    /// When the env argument names a training run folder, switch to that run's env and env
    /// config (any --set still applies on top) and return the folder.
    pub fn resolve_run(&mut self) -> anyhow::Result<Option<PathBuf>> {
        let path = PathBuf::from(&self.env);
        if !is_run_dir(&path) {
            return Ok(None);
        }
        let info: ferrogym::agent::RunInfo = serde_json::from_str(&std::fs::read_to_string(path.join("run.json"))?)
            .with_context(|| format!("parsing {}", path.join("run.json").display()))?;
        self.env = info.env.clone();
        if self.config.is_none() {
            let mut sets = config_as_sets(&info.env_config);
            sets.append(&mut self.set);
            self.set = sets;
        }
        Ok(Some(path))
    }
}

/// Builds the actor for a policy choice on an env with `spec`.
pub fn make_actor(choice: &PolicyChoice, spec: &ferrogym::envs::EnvSpec, seed: u64) -> anyhow::Result<Box<dyn ferrogym::eval::Actor>> {
    match choice {
        PolicyChoice::Zero => Ok(Box::new(ferrogym::eval::ZeroActor)),
        PolicyChoice::Random => Ok(Box::new(ferrogym::eval::RandomActor::new(spec, seed))),
        #[cfg(feature = "torch")]
        PolicyChoice::Run(dir) => {
            let (policy, info) = ferrogym::agent::policy::TrainedPolicy::load(dir)?;
            anyhow::ensure!(
                info.env == spec.id && policy.obs_dim() == spec.observation.size(),
                "the policy in {} was trained on {} with {} observations; this env is {} with {}",
                dir.display(),
                info.env,
                policy.obs_dim(),
                spec.id,
                spec.observation.size()
            );
            Ok(Box::new(policy))
        }
        #[cfg(not(feature = "torch"))]
        PolicyChoice::Run(dir) => anyhow::bail!(
            "{} is a trained policy, but this ferrogym was built without the `torch` feature",
            dir.display()
        ),
    }
}
