//! Arguments shared by the commands that build envs: which env, its config, the models folder.
//!
//! One scheme in every command: the env's config is `--env-config FILE` (TOML, or JSON when the
//! name ends in .json) and then `--set KEY=VALUE` fields; the trainer's config (train only) is
//! `--train-config FILE` and then `--hp KEY=VALUE` fields. Configs travel as values
//! (`serde_json::Value` for envs, `toml::Table` for the trainer) straight to where they are used.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use ferrogym::agent::RunDir;
use ferrogym::batch::{AutoresetMode, Batch, BatchOptions};
use ferrogym::envs::config::parse_json;
use ferrogym::envs::EnvContext;

/// An env's config on the command line: a file, then single fields.
#[derive(Args, Debug, Clone, Default)]
pub struct EnvConfigArgs {
    /// Env config file: a table of the env's config fields (see `ferrogym envs`), in TOML, or in
    /// JSON when the name ends in .json.
    #[arg(long, value_name = "FILE")]
    pub env_config: Option<PathBuf>,
    /// An env config field as KEY=VALUE (VALUE parsed as JSON, else taken as a string); repeatable,
    /// applied after --env-config. Example: --set task=task2 --set gravity_compensation=false
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// The environment variable a token may come in (`serve`, `bench --grpc`), instead of a file.
pub const TOKEN_ENV: &str = "FERROGYM_TOKEN";

/// The bearer token: the contents of `file` (surrounding whitespace trimmed) when given, else
/// `$FERROGYM_TOKEN` when set and not empty, else none. Tokens never come from the command line,
/// where every user of the machine can read them in the process list.
pub fn read_token(file: Option<&Path>) -> anyhow::Result<Option<String>> {
    let Some(path) = file else {
        return Ok(std::env::var(TOKEN_ENV).ok().map(|t| t.trim().to_string()).filter(|t| !t.is_empty()));
    };
    let text = std::fs::read_to_string(path).with_context(|| format!("reading the token file {}", path.display()))?;
    let token = text.trim();
    anyhow::ensure!(!token.is_empty(), "the token file {} is empty", path.display());
    anyhow::ensure!(
        !token.contains(['\n', '\r']),
        "the token file {} holds more than one line; put the token alone in it",
        path.display()
    );
    {
        use std::os::unix::fs::PermissionsExt;
        if std::fs::metadata(path).is_ok_and(|m| m.permissions().mode() & 0o077 != 0) {
            tracing::warn!("the token file {} is readable by other users (chmod 600 it)", path.display());
        }
    }
    Ok(Some(token.to_string()))
}

/// Reads a config file (TOML or JSON) into a JSON value.
pub fn read_config_file(path: &Path) -> anyhow::Result<serde_json::Value> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    if path.extension().is_some_and(|e| e == "json") {
        return parse_json(&text).with_context(|| format!("parsing {} as JSON", path.display()));
    }
    let value: toml::Value = toml::from_str(&text).with_context(|| format!("parsing {} as TOML", path.display()))?;
    Ok(serde_json::to_value(value)?)
}

impl EnvConfigArgs {
    /// The env config: `base` (e.g. a training run's env config), or the --env-config file's
    /// fields in its place when one is given, then each --set.
    pub fn apply_to(&self, base: serde_json::Value) -> anyhow::Result<serde_json::Value> {
        let mut value = match &self.env_config {
            Some(path) => read_config_file(path)?,
            None => base,
        };
        let map = value.as_object_mut().ok_or_else(|| anyhow::anyhow!("an env config must be a table of fields"))?;
        for kv in &self.set {
            let (k, v) = kv.split_once('=').ok_or_else(|| anyhow::anyhow!("--set expects KEY=VALUE, got {kv:?}"))?;
            // JSON if it parses (a repeated key is an error, not a string), else a string.
            let v = match parse_json(v) {
                Ok(v) => v,
                Err(e) if serde_json::from_str::<serde::de::IgnoredAny>(v).is_ok() => {
                    anyhow::bail!("--set {k}: {e}")
                }
                Err(_) => serde_json::Value::String(v.to_string()),
            };
            map.insert(k.to_string(), v);
        }
        Ok(value)
    }

    /// The env config from --env-config and --set alone.
    pub fn value(&self) -> anyhow::Result<serde_json::Value> {
        self.apply_to(serde_json::json!({}))
    }
}

/// Which env to build and how.
#[derive(Args, Debug, Clone)]
pub struct EnvArgs {
    /// Registered env id (see `ferrogym envs`), e.g. panda-reach or mjcf; or a training run
    /// folder, meaning its env with its env config (which --env-config replaces and --set
    /// amends).
    pub env: String,
    /// The env's config.
    #[command(flatten)]
    pub config: EnvConfigArgs,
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

/// How videos look (`rollout --video`, `eval --video`).
#[derive(Args, Debug, Clone)]
pub struct VideoArgs {
    /// Camera for videos (default: the env's first; the server's CreateSession lists an env's
    /// cameras, e.g. panda-reach: front, side; capsule-track: top, track; servicer-sync: chase,
    /// servicer; mjcf: the model's cameras, free, track).
    #[arg(long)]
    pub camera: Option<String>,
    /// Video frame width, pixels (even).
    #[arg(long, default_value_t = 640)]
    pub width: usize,
    /// Video frame height, pixels (even).
    #[arg(long, default_value_t = 480)]
    pub height: usize,
    /// Write the episode's step, last reward and return over each frame.
    #[arg(long)]
    pub overlay: bool,
    /// Shadow mapping (several times slower in software rendering).
    #[arg(long)]
    pub shadows: bool,
}

impl VideoArgs {
    /// The frame request these options describe.
    pub fn request(&self) -> ferrogym::frames::FrameRequest {
        ferrogym::frames::FrameRequest {
            camera: self.camera.clone(),
            width: self.width,
            height: self.height,
            shadows: self.shadows,
            ..ferrogym::frames::FrameRequest::default()
        }
    }
}

/// The env a command builds: its id and config, and the run folder it came from.
#[derive(Clone, Debug)]
pub struct EnvChoice {
    /// Registered env id.
    pub id: String,
    /// The env's config.
    pub config: serde_json::Value,
    /// The training run folder named instead of an env id, if one was.
    pub run: Option<PathBuf>,
}

/// True when `path` is a training run folder.
pub fn is_run_dir(path: &Path) -> bool {
    RunDir::new(path).holds_run()
}

impl EnvArgs {
    /// The env of the env argument with its config (see [`EnvArgs::resolve_name`]).
    pub fn resolve(&self) -> anyhow::Result<EnvChoice> {
        self.resolve_name(&self.env)
    }

    /// The env `name` stands for: a registered id with the config of --env-config and --set; or,
    /// when `name` is a training run folder, that run's env with its env config (replaced by
    /// --env-config when given), then --set.
    pub fn resolve_name(&self, name: &str) -> anyhow::Result<EnvChoice> {
        let path = Path::new(name);
        if !is_run_dir(path) {
            // Env ids never hold a '/': a path that is no run folder is a mistyped run, not an env.
            anyhow::ensure!(
                !name.contains('/') && !path.is_dir(),
                "{name} is not a training run folder (it has no run.json{}); name a registered env id \
                 (see `ferrogym envs`) or a folder written by `ferrogym train --out`",
                if path.exists() { "" } else { ": no such folder" }
            );
            return Ok(EnvChoice { id: name.to_string(), config: self.config.value()?, run: None });
        }
        let info = RunDir::new(path).read_info()?;
        Ok(EnvChoice { id: info.env, config: self.config.apply_to(info.env_config)?, run: Some(path.to_path_buf()) })
    }

    /// Builds a batch of --num-envs envs `env_id` with `config`, on --threads workers.
    pub fn batch(&self, env_id: &str, config: &serde_json::Value, autoreset: AutoresetMode) -> anyhow::Result<Batch> {
        let ctx = EnvContext::new(&self.models_dir);
        let options = BatchOptions { threads: self.threads, autoreset };
        Ok(Batch::new(&ctx, env_id, config, self.num_envs, options)?)
    }
}
