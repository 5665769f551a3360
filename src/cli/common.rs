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
