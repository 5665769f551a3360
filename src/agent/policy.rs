//! A trained policy loaded from a run folder, for `ferrogym eval RUN` and `ferrogym rollout
//! --policy RUN`: the Gaussian's mean (deterministic), clipped to the action bounds, behind the
//! observation normalisation the policy was trained with.

use std::path::Path;

use super::net::{copy_into, tensor2, ActorCritic};
use super::normalize::RunningMeanStd;
use super::run_dir::{RunDir, RunInfo};
use crate::eval::Actor;
use crate::Result;

/// A loaded policy.
pub struct TrainedPolicy {
    net: ActorCritic,
    obs_rms: Option<RunningMeanStd>,
    obs_clip: f64,
    low: Vec<f32>,
    high: Vec<f32>,
    /// Normalised observations of the last call.
    x: Vec<f32>,
    /// The Gaussian's means of the last call.
    mean: Vec<f32>,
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
        let dir = RunDir::new(run);
        let info = dir.read_info()?;
        let file = dir.latest_policy(&info)?;
        tch::set_num_threads(1);
        let mut net = ActorCritic::new(file.net.clone());
        dir.load_weights(&mut net.vs, &file.weights)?;
        let policy = TrainedPolicy {
            net,
            obs_rms: file.obs_rms,
            obs_clip: file.obs_clip,
            low: info.action_low.clone(),
            high: info.action_high.clone(),
            x: Vec::new(),
            mean: Vec::new(),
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
        // Buffers grow to the largest batch seen, then are reused.
        self.x.clear();
        self.x.extend_from_slice(obs);
        if let Some(rms) = &self.obs_rms {
            rms.normalize(&mut self.x, self.obs_clip);
        }
        self.mean.resize(rows * a, 0.0);
        tch::no_grad(|| copy_into(&self.net.forward(&tensor2(&self.x, rows, o)).0, &mut self.mean));
        for (j, (dst, m)) in actions.iter_mut().zip(&self.mean).enumerate() {
            *dst = m.clamp(self.low[j % a], self.high[j % a]);
        }
    }
}
