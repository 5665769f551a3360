//! The registry of env ids, and the context envs are made in (models directory, model cache).

use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};
use std::sync::{Arc, Mutex};

use super::evaluation::{MakeMetrics, Scenario};
use super::{ConfigField, Env};
use crate::mujoco::{LoadOptions, MjError, Model};
use crate::{Error, Result};

/// A registered env: its id, a one-line summary, its config schema and its constructor.
pub struct EnvEntry {
    /// The id clients name, e.g. "mjcf".
    pub id: &'static str,
    /// One line on what it is.
    pub summary: &'static str,
    /// The config fields with defaults and docs.
    pub config_schema: fn() -> Vec<ConfigField>,
    /// Makes one instance from a JSON config (missing keys take defaults, unknown keys fail).
    pub make: fn(&EnvContext, &serde_json::Value) -> Result<Box<dyn Env>>,
    /// The named config patches `ferrogym eval --scenario` offers; the first is the baseline.
    pub scenarios: &'static [Scenario],
    /// The env's own evaluation metrics (what its paper judges by), if any.
    pub metrics: Option<MakeMetrics>,
}

static REGISTRY: &[EnvEntry] =
    &[super::mjcf::ENTRY, super::panda_reach::ENTRY, super::servicer::ENTRY, super::capsule_track::ENTRY];

/// All registered envs.
pub fn registry() -> &'static [EnvEntry] {
    REGISTRY
}

/// The entry for `id`.
///
/// # Errors
/// [`Error::UnknownEnv`] listing the registered ids.
pub fn lookup(id: &str) -> Result<&'static EnvEntry> {
    REGISTRY.iter().find(|e| e.id == id).ok_or_else(|| Error::UnknownEnv {
        id: id.to_string(),
        known: REGISTRY.iter().map(|e| e.id.to_string()).collect(),
    })
}

/// Makes one instance of env `id` with `config`.
///
/// # Errors
/// Unknown id, invalid config, or a model that fails to load.
pub fn make(ctx: &EnvContext, id: &str, config: &serde_json::Value) -> Result<Box<dyn Env>> {
    (lookup(id)?.make)(ctx, config)
}

/// Where envs are made: the models directory users may name files in, the buffer caps for
/// loading, and a cache so that the envs of one batch share one compiled model.
pub struct EnvContext {
    models_dir: PathBuf,
    load_options: LoadOptions,
    cache: Mutex<HashMap<String, Arc<Model>>>,
}

impl EnvContext {
    /// A context over `models_dir` with default [`LoadOptions`].
    pub fn new(models_dir: impl Into<PathBuf>) -> Self {
        EnvContext {
            models_dir: models_dir.into(),
            load_options: LoadOptions::default(),
            cache: Mutex::new(HashMap::new()),
        }
    }

    /// The models directory.
    pub fn models_dir(&self) -> &Path {
        &self.models_dir
    }

    /// The load options in effect.
    pub fn load_options(&self) -> &LoadOptions {
        &self.load_options
    }

    /// The models directory's real path.
    fn root(&self) -> Result<PathBuf> {
        self.models_dir.canonicalize().map_err(|source| Error::Io { context: "the models directory".into(), source })
    }

    /// Resolves a user-given model path inside the models directory. Errors name the path as
    /// given (relative to the models directory), never the directory's own location.
    ///
    /// # Errors
    /// [`Error::PathEscape`] for absolute paths, `..`, or a symlink that leads outside;
    /// [`MjError::FileNotFound`] when there is no such file.
    pub fn resolve_model_path(&self, relative: &str) -> Result<PathBuf> {
        let escape = || Error::PathEscape { path: relative.to_string(), models_dir: self.models_dir.clone() };
        let rel = Path::new(relative);
        if relative.is_empty() || !rel.components().all(|c| matches!(c, Component::Normal(_) | Component::CurDir)) {
            return Err(escape());
        }
        let joined = self.models_dir.join(rel);
        if !joined.is_file() {
            return Err(MjError::FileNotFound { path: rel.to_path_buf() }.into());
        }
        let root = self.root()?;
        let real = joined.canonicalize().map_err(|source| Error::Io {
            context: format!("model path {}", crate::error::quoted(relative)),
            source,
        })?;
        if !real.starts_with(&root) {
            return Err(escape());
        }
        Ok(real)
    }

    /// Loads (once per context) the model at `relative` inside the models directory, after
    /// checking that every file it names (includes, assets) is inside the models directory too
    /// ([`super::model_files`]). MuJoCo's messages name files relative to the models directory.
    ///
    /// # Errors
    /// As [`EnvContext::resolve_model_path`], [`Error::ModelFileEscape`], or MuJoCo's compile
    /// error.
    pub fn model(&self, relative: &str) -> Result<Arc<Model>> {
        let path = self.resolve_model_path(relative)?;
        let root = self.root()?;
        super::model_files::check_model_files(&root, &path)?;
        let key = format!("file:{}", path.display());
        self.cached(&key, || {
            Model::from_xml(&path, &self.load_options).map_err(|e| match e {
                MjError::Load { message, .. } => {
                    let prefix = format!("{}/", root.display());
                    MjError::Load { source_name: relative.to_string(), message: message.replace(&prefix, "") }.into()
                }
                other => other.into(),
            })
        })
    }

    /// Returns the model cached under `key`, building it with `build` the first time.
    ///
    /// # Errors
    /// Whatever `build` returns.
    pub fn cached(&self, key: &str, build: impl FnOnce() -> Result<Model>) -> Result<Arc<Model>> {
        if let Some(m) = self.cache.lock().unwrap_or_else(|e| e.into_inner()).get(key) {
            return Ok(Arc::clone(m));
        }
        let model = Arc::new(build()?);
        let mut cache = self.cache.lock().unwrap_or_else(|e| e.into_inner());
        Ok(Arc::clone(cache.entry(key.to_string()).or_insert(model)))
    }
}

/// One registered env as listings show it (`ferrogym envs` and the server's ListEnvs).
pub struct EnvListing {
    /// The id clients name.
    pub id: &'static str,
    /// One line on what it is.
    pub summary: &'static str,
    /// The config fields with defaults and docs.
    pub config: Vec<ConfigField>,
    /// The spec with the default config (the spec can depend on the config, e.g. the model),
    /// or why it cannot be built (e.g. a missing asset).
    pub default_spec: Result<super::EnvSpec>,
    /// The names of the evaluation scenarios the env offers (`ferrogym eval --scenario`).
    pub scenarios: Vec<&'static str>,
}

/// Every registered env, in registry order, with its config schema and its default spec made
/// in `ctx`: the one listing behind `ferrogym envs` and the server's ListEnvs.
pub fn listing(ctx: &EnvContext) -> Vec<EnvListing> {
    REGISTRY
        .iter()
        .map(|e| EnvListing {
            id: e.id,
            summary: e.summary,
            config: (e.config_schema)(),
            default_spec: (e.make)(ctx, &serde_json::Value::Null).map(|env| env.spec().clone()),
            scenarios: e.scenarios.iter().map(|s| s.name).collect(),
        })
        .collect()
}
