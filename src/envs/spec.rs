//! Spec types: what an env's observations, actions and per-step info look like.

use serde::Serialize;

use crate::{Error, Result};

/// A named slice of a flat tensor, for documentation and for clients that want to split it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FieldSpec {
    /// Name of the part, e.g. "qpos".
    pub name: String,
    /// Index of its first element in the flat tensor.
    pub offset: usize,
    /// Number of elements.
    pub len: usize,
    /// What it is, with unit and scaling.
    pub doc: String,
}

/// A named f32 tensor with a shape and element-wise bounds (±inf where unbounded).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TensorSpec {
    /// Name, e.g. "observation".
    pub name: String,
    /// Shape; a flat vector has one dimension.
    pub shape: Vec<usize>,
    /// Lower bound per element (length = product of shape).
    pub low: Vec<f32>,
    /// Upper bound per element.
    pub high: Vec<f32>,
    /// Named parts of the flat tensor, in order, covering it.
    pub fields: Vec<FieldSpec>,
}

/// One named part of a flat tensor as [`TensorSpec::from_fields`] takes it: name, doc, and the
/// (low, high) bounds of each of its elements.
pub type FieldParts = (String, String, Vec<(f32, f32)>);

impl TensorSpec {
    /// Builds a flat tensor spec from its parts: each part has a name, doc and per-element bounds.
    pub fn from_fields(name: &str, parts: Vec<FieldParts>) -> TensorSpec {
        let mut low = Vec::new();
        let mut high = Vec::new();
        let mut fields = Vec::new();
        for (field, doc, bounds) in parts {
            fields.push(FieldSpec { name: field, offset: low.len(), len: bounds.len(), doc });
            for (lo, hi) in bounds {
                low.push(lo);
                high.push(hi);
            }
        }
        TensorSpec { name: name.to_string(), shape: vec![low.len()], low, high, fields }
    }

    /// Number of elements.
    pub fn size(&self) -> usize {
        self.shape.iter().product()
    }

    /// True when every element lies within its bounds (NaN never does).
    pub fn contains(&self, x: &[f32]) -> bool {
        x.len() == self.size()
            && x.iter().zip(self.low.iter().zip(&self.high)).all(|(v, (lo, hi))| *v >= *lo && *v <= *hi)
    }

    /// Checks an action-like input: right length, every value finite.
    ///
    /// # Errors
    /// [`Error::InvalidAction`] naming the first problem.
    pub fn check_input(&self, x: &[f32]) -> Result<()> {
        if x.len() != self.size() {
            return Err(Error::InvalidAction(format!(
                "{} needs {} values (shape {:?}), got {}",
                self.name,
                self.size(),
                self.shape,
                x.len()
            )));
        }
        if let Some((i, v)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::InvalidAction(format!("{}[{i}] is {v}; every value must be finite", self.name)));
        }
        Ok(())
    }
}

/// One named scalar an env reports every step (a reward term, an error, a diagnostic).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InfoSpec {
    /// Name, e.g. "reward_distance" or "distance_m".
    pub name: String,
    /// What it is.
    pub doc: String,
    /// Unit, e.g. "m"; empty when dimensionless.
    pub unit: String,
    /// True for reward terms: the reward terms of a step sum to its reward.
    pub reward_term: bool,
}

impl InfoSpec {
    /// A reward term.
    pub fn reward(name: &str, doc: &str) -> InfoSpec {
        InfoSpec { name: name.into(), doc: doc.into(), unit: String::new(), reward_term: true }
    }
    /// A diagnostic that is not part of the reward.
    pub fn metric(name: &str, unit: &str, doc: &str) -> InfoSpec {
        InfoSpec { name: name.into(), doc: doc.into(), unit: unit.into(), reward_term: false }
    }
}

/// Everything a client needs to know about an env instance.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EnvSpec {
    /// Registered id, e.g. "mjcf".
    pub id: String,
    /// The observation tensor.
    pub observation: TensorSpec,
    /// The action tensor.
    pub action: TensorSpec,
    /// The per-step info scalars, in the order envs write them.
    pub info: Vec<InfoSpec>,
    /// Simulated time per env step (s).
    pub control_period_s: f64,
    /// Physics steps per env step.
    pub physics_steps_per_step: u32,
    /// Episode length limit in env steps; reaching it truncates the episode.
    pub max_episode_steps: u32,
    /// The largest reward one step can earn, where the env's reward has one (trainers compute
    /// regret against `reward_max_per_step × episode length`); `None` when unbounded or unknown.
    pub reward_max_per_step: Option<f64>,
    /// The image observation, where the env observes pixels (`obs_mode` pixels or
    /// state+pixels): each step's frames beside the f32 observation; None for state only.
    pub pixels: Option<PixelSpec>,
}

/// An image observation: uint8 `[height, width, channels]`, top row first, the channels the
/// RGB of `frame_stack` consecutive frames, oldest first.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct PixelSpec {
    /// Rows.
    pub height: usize,
    /// Columns.
    pub width: usize,
    /// 3 × `frame_stack`.
    pub channels: usize,
    /// Frames stacked along the channels.
    pub frame_stack: usize,
    /// The camera the frames are rendered from.
    pub camera: String,
}

impl PixelSpec {
    /// Bytes of one image.
    pub fn size(&self) -> usize {
        self.height * self.width * self.channels
    }
}

impl EnvSpec {
    /// Index of an info scalar by name.
    pub fn info_index(&self, name: &str) -> Option<usize> {
        self.info.iter().position(|i| i.name == name)
    }
}
