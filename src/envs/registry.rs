//! The registry of env ids, and the context envs are made in (models directory, model cache).

use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use super::evaluation::{MakeMetrics, Scenario};
use super::memory::{describe_bytes, SessionMemory};
use super::{ConfigField, Env};
use crate::mujoco::sandbox::{CompileLimits, Compiler};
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
    /// Its model-based controllers by `--policy` name (`mpc`, `lp-mpc`); empty if none.
    pub controllers: &'static [Controller],
}

/// A model-based controller an env offers as a `--policy` name.
pub struct Controller {
    /// The name `--policy` takes, e.g. "mpc".
    pub name: &'static str,
    /// Makes it for envs of a JSON config.
    pub make: MakeController,
}

/// Makes an env's model-based controller for envs of a JSON config.
pub type MakeController = fn(&serde_json::Value) -> Result<Box<dyn crate::eval::Actor>>;

static REGISTRY: &[EnvEntry] = &[
    super::mjcf::ENTRY,
    super::panda_reach::ENTRY,
    super::servicer::ENTRY,
    super::capsule_track::ENTRY,
    super::capsule_track::ENTRY_V1,
];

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
    let entry = lookup(id)?;
    let common = split_common_config(id, config)?;
    let mut env = (entry.make)(ctx, &common.own)?;
    if !common.randomise.is_empty() {
        let randomised = super::randomise::Randomised::new(env, &common.randomise)?;
        // The first draw copies the shared model for this env alone: charge the copy now.
        let bytes = randomised.physics_model().bytes() as u64;
        ctx.charge_extra(bytes, &format!("a randomised {id} env's own model copy: {}", describe_bytes(bytes)))?;
        env = Box::new(randomised);
    }
    if let Some(request) = common.pixels {
        let bytes = super::pixels::RENDERER_BYTES + request.image_bytes();
        ctx.charge_extra(
            bytes,
            &format!("a pixel-observing {id} env's renderer and images: {}", describe_bytes(bytes)),
        )?;
        env = Box::new(super::pixels::Pixels::new(env, request)?);
    }
    Ok(env)
}

/// A config split into the env's own keys and the keys every env takes (`randomise`,
/// `obs_mode`, `pixels`), which [`make`] implements by wrapping the env.
pub struct CommonConfig {
    /// The env's own keys.
    pub own: serde_json::Value,
    /// The domain randomisation table (empty: nothing drawn).
    pub randomise: super::randomise::RandomiseSpec,
    /// The image observation, where one is asked for.
    pub pixels: Option<super::pixels::PixelRequest>,
}

/// Splits `config` as [`CommonConfig`] says.
///
/// # Errors
/// [`Error::InvalidConfig`] for a malformed `randomise`, `obs_mode` or `pixels`.
pub fn split_common_config(id: &str, config: &serde_json::Value) -> Result<CommonConfig> {
    let (mut own, randomise) = super::randomise::split_config(id, config)?;
    let pixels = match &mut own {
        serde_json::Value::Object(map) => super::pixels::take_request(id, map)?,
        _ => None,
    };
    Ok(CommonConfig { own, randomise, pixels })
}

/// Where envs are made: the models directory users may name files in, the buffer caps for
/// loading, a cache so that the envs of one batch share one compiled model, and — in the server —
/// how untrusted models are compiled and whose memory budget the models are charged to.
pub struct EnvContext {
    models_dir: PathBuf,
    load_options: LoadOptions,
    cache: Mutex<HashMap<String, Arc<Model>>>,
    /// Compiles the models users name in child processes (None: in this process).
    compiler: Option<(Arc<Compiler>, Duration)>,
    /// The session memory models are charged to, and how many envs (mjData) each model gets.
    memory: Option<(Arc<SessionMemory>, usize)>,
}

impl EnvContext {
    /// A context over `models_dir` with default [`LoadOptions`], compiling in this process and
    /// charging no budget (the command-line tools, where the user runs their own models).
    pub fn new(models_dir: impl Into<PathBuf>) -> Self {
        EnvContext {
            models_dir: models_dir.into(),
            load_options: LoadOptions::default(),
            cache: Mutex::new(HashMap::new()),
            compiler: None,
            memory: None,
        }
    }

    /// Compiles the model files users name ([`EnvContext::model`]) with `compiler`, in a child
    /// process each, allowed `timeout` and the memory the session may still take (see
    /// [`crate::mujoco::sandbox`]). The built-in envs' own models are still compiled in this
    /// process: they come with ferrogym, not from clients.
    pub fn with_compiler(mut self, compiler: Arc<Compiler>, timeout: Duration) -> Self {
        self.compiler = Some((compiler, timeout));
        self
    }

    /// Charges every model this context compiles — its bytes plus `envs` mjData of it — to
    /// `memory`, before any of those mjData is made.
    pub fn with_memory(mut self, memory: Arc<SessionMemory>, envs: usize) -> Self {
        self.memory = Some((memory, envs));
        self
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
    /// ([`super::model_files`]). With a compiler ([`EnvContext::with_compiler`]) the model is
    /// compiled in a child process, and its sizes are charged before it is loaded here.
    /// MuJoCo's messages name files relative to the models directory.
    ///
    /// # Errors
    /// As [`EnvContext::resolve_model_path`], [`Error::ModelFileEscape`], MuJoCo's compile
    /// error, [`MjError::ResourceLimit`] for a compile past its memory or time limit, or
    /// [`Error::LimitExceeded`] over the memory budget.
    pub fn model(&self, relative: &str) -> Result<Arc<Model>> {
        let path = self.resolve_model_path(relative)?;
        let root = self.root()?;
        super::model_files::check_model_files(&root, &path)?;
        let key = format!("file:{}", path.display());
        let prefix = format!("{}/", root.display());
        let relative_paths = |e: MjError| -> Error {
            match e {
                MjError::Load { message, .. } => {
                    MjError::Load { source_name: relative.to_string(), message: message.replace(&prefix, "") }.into()
                }
                MjError::ResourceLimit(message) => MjError::ResourceLimit(message.replace(&prefix, "")).into(),
                other => other.into(),
            }
        };
        let Some((compiler, timeout)) = &self.compiler else {
            return self
                .cached_as(&key, relative, || Model::from_xml(&path, &self.load_options).map_err(relative_paths));
        };
        if let Some(m) = self.lookup(&key) {
            return Ok(m);
        }
        let memory_bytes = self.memory.as_ref().map_or(u64::MAX, |(m, _)| m.session_room());
        let limits = CompileLimits { memory_bytes, time: *timeout };
        let compiled = compiler.compile_file(&path, &self.load_options, &limits).map_err(relative_paths)?;
        self.charge(relative, compiled.model_bytes, compiled.data_bytes)?;
        let model = compiled.load(relative.to_string()).map_err(relative_paths)?;
        Ok(self.insert(&key, model))
    }

    /// Returns the model cached under `key`, building it with `build` the first time (in this
    /// process: for the built-in envs' own models) and charging it to the session's memory.
    ///
    /// # Errors
    /// Whatever `build` returns; [`Error::LimitExceeded`] over the memory budget.
    pub fn cached(&self, key: &str, build: impl FnOnce() -> Result<Model>) -> Result<Arc<Model>> {
        self.cached_as(key, key, build)
    }

    /// [`EnvContext::cached`], naming the model `name` in budget errors.
    fn cached_as(&self, key: &str, name: &str, build: impl FnOnce() -> Result<Model>) -> Result<Arc<Model>> {
        if let Some(m) = self.lookup(key) {
            return Ok(m);
        }
        let model = build()?;
        if self.memory.is_some() {
            // Measuring the mjData makes one (a trusted model here): only when there is a budget.
            self.charge(name, model.bytes() as u64, model.data_bytes() as u64)?;
        }
        Ok(self.insert(key, model))
    }

    fn lookup(&self, key: &str) -> Option<Arc<Model>> {
        self.cache.lock().unwrap_or_else(|e| e.into_inner()).get(key).cloned()
    }

    fn insert(&self, key: &str, model: Model) -> Arc<Model> {
        let mut cache = self.cache.lock().unwrap_or_else(|e| e.into_inner());
        Arc::clone(cache.entry(key.to_string()).or_insert_with(|| Arc::new(model)))
    }

    /// Charges what one env holds beside its mjData (a model copy, a renderer), as `what`.
    fn charge_extra(&self, bytes: u64, what: &str) -> Result<()> {
        let Some((memory, _)) = &self.memory else { return Ok(()) };
        memory.charge(bytes, what)
    }

    /// Charges a model of `model_bytes` and one mjData of `data_bytes` per env.
    fn charge(&self, name: &str, model_bytes: u64, data_bytes: u64) -> Result<()> {
        let Some((memory, envs)) = &self.memory else { return Ok(()) };
        let envs = *envs as u64;
        let bytes = data_bytes.saturating_mul(envs).saturating_add(model_bytes);
        // How many envs of this model the budget has room for now, for the refusal to say.
        let fit = memory.room().saturating_sub(model_bytes) / data_bytes.max(1);
        let what = format!(
            "model {}: {} + {envs} env(s) × {} of mjData; {fit} env(s) of it would fit",
            crate::error::quoted(name),
            describe_bytes(model_bytes),
            describe_bytes(data_bytes)
        );
        memory.charge(bytes, &what)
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
            config: (e.config_schema)()
                .into_iter()
                .chain([super::randomise::config_field()])
                .chain(super::pixels::config_fields())
                .collect(),
            default_spec: (e.make)(ctx, &serde_json::Value::Null).map(|env| env.spec().clone()),
            scenarios: e.scenarios.iter().map(|s| s.name).collect(),
        })
        .collect()
}
