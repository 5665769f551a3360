//! A trained policy loaded from a run folder, for `ferrogym eval RUN` and `ferrogym rollout
//! --policy RUN`: deterministic — the Gaussian's mean (PPO, A2C), SAC's squashed mean action or
//! DDPG's/TD3's μ(s), clipped to the action bounds, behind the observation normalisation the policy was trained
//! with (policy.json's `kind` says which network).

use std::path::Path;

use tch::nn;

use super::net::{copy_into, tensor2, ActorCritic, NetSpec};
use super::normalize::RunningMeanStd;
use super::run_dir::{PolicyKind, RunDir, RunInfo};
use super::sac_net::SquashedGaussianActor;
use super::td3_net::DeterministicActor;
use crate::eval::Actor;
use crate::Result;

/// The network of a loaded policy.
enum PolicyNet {
    /// PPO's and A2C's actor-critic.
    Gaussian(ActorCritic),
    /// SAC's actor (its variables kept with it).
    Squashed { _vs: nn::VarStore, actor: SquashedGaussianActor },
    /// DDPG's and TD3's actor (its variables kept with it).
    Deterministic { _vs: nn::VarStore, actor: DeterministicActor },
}

/// A loaded policy.
pub struct TrainedPolicy {
    net: PolicyNet,
    spec: NetSpec,
    obs_rms: Option<RunningMeanStd>,
    obs_clip: f64,
    low: Vec<f32>,
    high: Vec<f32>,
    /// Normalised observations of the last call.
    x: Vec<f32>,
    /// The mean actions of the last call.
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
        let net = match file.kind {
            PolicyKind::Gaussian => {
                let mut net = ActorCritic::new(file.net.clone());
                dir.load_weights(&mut net.vs, &file.weights)?;
                PolicyNet::Gaussian(net)
            }
            PolicyKind::SquashedGaussian => {
                let mut vs = nn::VarStore::new(tch::Device::Cpu);
                let (low, high) = (&info.action_low, &info.action_high);
                let actor =
                    SquashedGaussianActor::new(&vs.root(), file.net.obs_dim, &file.net.actor_hidden, low, high)?;
                dir.load_weights(&mut vs, &file.weights)?;
                PolicyNet::Squashed { _vs: vs, actor }
            }
            PolicyKind::Deterministic => {
                let mut vs = nn::VarStore::new(tch::Device::Cpu);
                let (low, high) = (&info.action_low, &info.action_high);
                let actor = DeterministicActor::new(&vs.root(), file.net.obs_dim, &file.net.actor_hidden, low, high)?;
                dir.load_weights(&mut vs, &file.weights)?;
                PolicyNet::Deterministic { _vs: vs, actor }
            }
        };
        let policy = TrainedPolicy {
            net,
            spec: file.net.clone(),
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
        self.spec.obs_dim
    }
}

impl Actor for TrainedPolicy {
    fn act(&mut self, obs: &[f32], actions: &mut [f32]) {
        let (o, a) = (self.spec.obs_dim, self.spec.act_dim);
        let rows = obs.len() / o;
        // Buffers grow to the largest batch seen, then are reused.
        self.x.clear();
        self.x.extend_from_slice(obs);
        if let Some(rms) = &self.obs_rms {
            rms.normalize(&mut self.x, self.obs_clip);
        }
        self.mean.resize(rows * a, 0.0);
        let x = tensor2(&self.x, rows, o);
        let mean = tch::no_grad(|| match &self.net {
            PolicyNet::Gaussian(net) => net.forward(&x).0,
            PolicyNet::Squashed { actor, .. } => actor.mean_action(&x),
            PolicyNet::Deterministic { actor, .. } => actor.forward(&x),
        });
        copy_into(&mean, &mut self.mean);
        for (j, (dst, m)) in actions.iter_mut().zip(&self.mean).enumerate() {
            *dst = m.clamp(self.low[j % a], self.high[j % a]);
        }
    }
}
