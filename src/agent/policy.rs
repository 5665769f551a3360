//! A trained policy loaded from a run folder, for `ferrogym eval RUN` and `ferrogym rollout
//! --policy RUN`: the Gaussian's mean (deterministic), clipped to the action bounds, behind the
//! observation normalisation the policy was trained with.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::net::{tensor2, to_vec, ActorCritic, NetSpec};
use super::normalize::RunningMeanStd;
use super::trainer::{read_json, CheckpointState};
use super::RunInfo;
use crate::eval::Actor;
use crate::{Error, Result};

/// policy.json: what a policy needs besides its weights.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PolicyFile {
    /// Network shape.
    pub net: NetSpec,
    /// Observation statistics (None when trained without normalisation).
    pub obs_rms: Option<RunningMeanStd>,
    /// Clip of normalised observations.
    pub obs_clip: f64,
    /// Weights file in the run folder.
    pub weights: String,
    /// Env steps it was trained for.
    pub global_step: u64,
}

/// A loaded policy.
pub struct TrainedPolicy {
    net: ActorCritic,
    obs_rms: Option<RunningMeanStd>,
    obs_clip: f64,
    low: Vec<f32>,
    high: Vec<f32>,
    /// Env steps it was trained for.
    pub global_step: u64,
}

impl TrainedPolicy {
    /// Loads the final policy of a run (policy.json), or its latest checkpoint when the run has
    /// not finished. Returns it with the run's description.
    ///
    /// # Errors
    /// Not a run folder, unreadable files, weights that do not fit the network.
    pub fn load(run: &Path) -> Result<(TrainedPolicy, RunInfo)> {
        let info: RunInfo = read_json(&run.join("run.json")).map_err(|e| {
            Error::InvalidArgument(format!("{} is not a training run folder (no readable run.json): {e}", run.display()))
        })?;
        let file = if run.join("policy.json").exists() {
            read_json::<PolicyFile>(&run.join("policy.json"))?
        } else {
            let state: CheckpointState = read_json(&run.join("checkpoint.json"))?;
            PolicyFile {
                net: info.net.clone(),
                obs_rms: info.train.norm_obs.then_some(state.obs_rms),
                obs_clip: info.train.obs_clip,
                weights: state.weights,
                global_step: state.global_step,
            }
        };
        tch::set_num_threads(1);
        let mut net = ActorCritic::new(file.net.clone());
        net.vs
            .load(run.join(&file.weights))
            .map_err(|e| Error::InvalidArgument(format!("loading {}: {e}", run.join(&file.weights).display())))?;
        let policy = TrainedPolicy {
            net,
            obs_rms: file.obs_rms,
            obs_clip: file.obs_clip,
            low: info.action_low.clone(),
            high: info.action_high.clone(),
            global_step: file.global_step,
        };
        Ok((policy, info))
    }

    /// Observation size it expects.
    pub fn obs_dim(&self) -> usize {
        self.net.spec().obs_dim
    }
}

impl Actor for TrainedPolicy {
    fn act(&mut self, obs: &[f32], actions: &mut [f32]) {
        let (o, a) = (self.net.spec().obs_dim, self.net.spec().act_dim);
        let rows = obs.len() / o;
        let mut x = obs.to_vec();
        if let Some(rms) = &self.obs_rms {
            rms.normalize(&mut x, self.obs_clip);
        }
        let mean = tch::no_grad(|| to_vec(&self.net.forward(&tensor2(&x, rows, o)).0));
        for (j, (dst, m)) in actions.iter_mut().zip(mean).enumerate() {
            *dst = m.clamp(self.low[j % a], self.high[j % a]);
        }
    }
}
