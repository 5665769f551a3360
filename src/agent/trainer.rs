//! The training loop: rollouts from the in-process batch engine (same-step autoreset, so a
//! truncated episode's last observation is at hand for bootstrapping), GAE, and PPO or A2C
//! updates; metrics per rollout; atomic checkpoints.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use tch::nn::OptimizerConfig;
use tch::{Kind, Tensor};

use super::config::Algo;
use super::gae::{compute_gae, explained_variance, GaeInput};
use super::loss::{a2c_loss, ppo_loss, LossInput, PpoCoefs};
use super::net::{gaussian_entropy, gaussian_log_prob, tensor2, to_vec, ActorCritic, NetSpec};
use super::normalize::{RewardScaler, RunningMeanStd};
use super::{io_at, write_atomic, RunInfo};
use crate::batch::Batch;
use crate::{Error, Result};

/// What one rollout + update reports (one row of metrics.csv).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct IterationMetrics {
    /// Rollouts done, counting this one.
    pub iteration: u64,
    /// Env steps so far (all envs).
    pub global_step: u64,
    /// Wall time of the run so far (s), over all resumes.
    pub time_s: f64,
    /// Env steps per second of this iteration (rollout + update).
    pub steps_per_s: f64,
    /// Episodes finished so far.
    pub episodes: u64,
    /// Mean return of the last `return_window` finished episodes (NaN before the first).
    pub mean_return: f64,
    /// Mean length of those episodes.
    pub mean_length: f64,
    /// Learning rate used.
    pub learning_rate: f64,
    /// Mean policy loss over the gradient steps.
    pub policy_loss: f64,
    /// Mean value loss.
    pub value_loss: f64,
    /// Mean policy entropy.
    pub entropy: f64,
    /// Mean approximate KL between the rollout policy and the updated one.
    pub approx_kl: f64,
    /// Mean fraction of clipped ratios (PPO).
    pub clip_fraction: f64,
    /// Explained variance of the value targets by the rollout's values.
    pub explained_variance: f64,
    /// Mean σ of the policy.
    pub action_std: f64,
    /// Cumulative seconds in batch.step (physics).
    pub sim_s: f64,
    /// Cumulative seconds choosing actions during rollouts (normalisation + forward pass).
    pub act_s: f64,
    /// Cumulative seconds in GAE and gradient updates.
    pub learn_s: f64,
}

impl IterationMetrics {
    /// The CSV header.
    pub const CSV_HEADER: &'static str = "iteration,global_step,time_s,steps_per_s,episodes,mean_return,mean_length,learning_rate,policy_loss,value_loss,entropy,approx_kl,clip_fraction,explained_variance,action_std,sim_s,act_s,learn_s";

    /// One CSV row.
    pub fn csv_row(&self) -> String {
        format!(
            "{},{},{:.3},{:.1},{},{:.3},{:.1},{:e},{:.6},{:.6},{:.5},{:.6},{:.4},{:.4},{:.4},{:.3},{:.3},{:.3}",
            self.iteration, self.global_step, self.time_s, self.steps_per_s, self.episodes, self.mean_return,
            self.mean_length, self.learning_rate, self.policy_loss, self.value_loss, self.entropy, self.approx_kl,
            self.clip_fraction, self.explained_variance, self.action_std, self.sim_s, self.act_s, self.learn_s
        )
    }
}

/// One finished training episode (one row of episodes.csv).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EpisodeRow {
    /// Env steps of the run when it ended.
    pub global_step: u64,
    /// Env that ran it.
    pub env: u32,
    /// Sum of (unscaled) rewards.
    pub episode_return: f64,
    /// Env steps.
    pub length: u32,
}

/// What a checkpoint holds besides the weights (checkpoint.json).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CheckpointState {
    /// Rollouts done.
    pub iteration: u64,
    /// Env steps done.
    pub global_step: u64,
    /// File (in the run folder) with the network weights.
    pub weights: String,
    /// Observation statistics.
    pub obs_rms: RunningMeanStd,
    /// Reward scaler.
    pub reward_scaler: RewardScaler,
    /// Episodes finished.
    pub episodes: u64,
    /// Recent episode returns and lengths (for the running mean).
    pub recent: Vec<(f64, u32)>,
    /// Cumulative timings (s): wall, sim, act, learn.
    pub timings: [f64; 4],
}

/// A run in progress.
pub struct Trainer {
    /// Run folder.
    pub dir: PathBuf,
    /// The run's description.
    pub info: RunInfo,
    batch: Batch,
    net: ActorCritic,
    opt: tch::nn::Optimizer,
    obs_rms: RunningMeanStd,
    reward_scaler: RewardScaler,
    obs: Vec<f32>,
    /// Rollouts done.
    pub iteration: u64,
    /// Env steps done.
    pub global_step: u64,
    episodes: u64,
    recent: std::collections::VecDeque<(f64, u32)>,
    timings: [f64; 4],
    new_episodes: Vec<EpisodeRow>,
}

fn torch_err(e: tch::TchError) -> Error {
    Error::Internal(format!("libtorch: {e}"))
}

impl Trainer {
    /// A fresh run on `batch` (which must be in same-step autoreset mode).
    ///
    /// # Errors
    /// A batch in another autoreset mode; batch errors on reset.
    pub fn new(dir: &Path, info: RunInfo, mut batch: Batch) -> Result<Trainer> {
        let cfg = &info.train;
        if batch.autoreset() != crate::batch::AutoresetMode::SameStep {
            return Err(Error::InvalidArgument("the trainer needs a same-step autoreset batch".into()));
        }
        tch::manual_seed(info.seed as i64);
        let threads = if cfg.torch_threads == 0 { crate::sysinfo::available_cores() } else { cfg.torch_threads };
        tch::set_num_threads(threads as i32);
        let spec = batch.spec().clone();
        let net = ActorCritic::new(NetSpec::new(cfg, spec.observation.size(), spec.action.size()));
        let opt = tch::nn::Adam::default().eps(1e-5).build(&net.vs, cfg.learning_rate).map_err(torch_err)?;
        let obs = batch.reset(None, Some(info.seed))?.obs.clone();
        let mut obs_rms = RunningMeanStd::new(spec.observation.size());
        if cfg.norm_obs {
            obs_rms.update(&obs);
        }
        Ok(Trainer {
            dir: dir.to_path_buf(),
            reward_scaler: RewardScaler::new(batch.num_envs(), cfg.gamma),
            info,
            batch,
            net,
            opt,
            obs_rms,
            obs,
            iteration: 0,
            global_step: 0,
            episodes: 0,
            recent: Default::default(),
            timings: [0.0; 4],
            new_episodes: Vec::new(),
        })
    }

    /// Continues the run in `dir` from its checkpoint: weights, normaliser statistics, counters.
    /// The envs start fresh episodes (seeded with seed + iteration) and Adam's moment estimates
    /// restart from zero (libtorch's optimizer state is not saved by tch).
    ///
    /// # Errors
    /// Missing or unreadable checkpoint files, a batch that does not match the run's network.
    pub fn resume(dir: &Path, info: RunInfo, batch: Batch) -> Result<Trainer> {
        let state: CheckpointState = read_json(&dir.join("checkpoint.json"))?;
        let mut t = Trainer::new(dir, info, batch)?;
        t.net.vs.load(dir.join(&state.weights)).map_err(torch_err)?;
        t.obs_rms = state.obs_rms;
        t.reward_scaler = state.reward_scaler;
        t.iteration = state.iteration;
        t.global_step = state.global_step;
        t.episodes = state.episodes;
        t.recent = state.recent.into_iter().collect();
        t.timings = state.timings;
        tch::manual_seed((t.info.seed ^ (state.iteration << 20)) as i64);
        t.obs = t.batch.reset(None, Some(t.info.seed.wrapping_add(state.iteration * 1_000_003)))?.obs.clone();
        Ok(t)
    }

    /// Starts from another run's final policy (weights and observation statistics), e.g. to
    /// adapt a trained capsule policy to a new stomach.
    ///
    /// # Errors
    /// The run has no policy, or its network's shape differs.
    pub fn init_from(&mut self, run: &Path) -> Result<()> {
        let file: super::policy::PolicyFile = read_json(&run.join("policy.json"))?;
        if &file.net != self.net.spec() {
            return Err(Error::InvalidArgument(format!(
                "{} has a network of shape {:?}, this run needs {:?}",
                run.display(),
                file.net,
                self.net.spec()
            )));
        }
        self.net.vs.load(run.join(&file.weights)).map_err(torch_err)?;
        if let Some(rms) = file.obs_rms {
            self.obs_rms = rms;
        }
        Ok(())
    }

    /// The networks.
    pub fn net(&self) -> &ActorCritic {
        &self.net
    }

    /// Observation statistics.
    pub fn obs_rms(&self) -> &RunningMeanStd {
        &self.obs_rms
    }

    /// Rollouts the run will do in total.
    pub fn total_iterations(&self) -> u64 {
        self.info.train.iterations()
    }

    /// Episodes finished since the last call (for episodes.csv).
    pub fn take_new_episodes(&mut self) -> Vec<EpisodeRow> {
        std::mem::take(&mut self.new_episodes)
    }

    /// Mean return of the recent episodes (NaN before the first).
    pub fn mean_recent_return(&self) -> f64 {
        if self.recent.is_empty() {
            return f64::NAN;
        }
        self.recent.iter().map(|r| r.0).sum::<f64>() / self.recent.len() as f64
    }

    fn normalized(&self, rows: &[f32]) -> Vec<f32> {
        normalized(&self.obs_rms, &self.info.train, rows)
    }

    /// One rollout of `n_steps` per env and one update.
    ///
    /// # Errors
    /// Batch errors (e.g. an env that cannot be built), non-finite losses.
    pub fn iterate(&mut self) -> Result<IterationMetrics> {
        let cfg = self.info.train.clone();
        let start = Instant::now();
        let spec = self.batch.spec().clone();
        let (n, o, a, t_len) = (self.batch.num_envs(), spec.observation.size(), spec.action.size(), cfg.n_steps);
        let len = n * t_len;
        let lr = if cfg.anneal_lr {
            cfg.learning_rate * (1.0 - self.iteration as f64 / self.total_iterations() as f64).max(0.0)
        } else {
            cfg.learning_rate
        };
        self.opt.set_lr(lr);

        let mut b_obs = Vec::with_capacity(len * o);
        let mut b_act = Vec::with_capacity(len * a);
        let (mut b_logp, mut b_val, mut b_rew) = (Vec::with_capacity(len), Vec::with_capacity(len), Vec::with_capacity(len));
        let mut b_next = vec![0.0f32; len];
        let (mut b_term, mut b_end) = (Vec::with_capacity(len), Vec::with_capacity(len));
        let mut actions = vec![0.0f32; n * a];
        for step in 0..t_len {
            let t0 = Instant::now();
            let x = self.normalized(&self.obs);
            let (act, logp, val) = tch::no_grad(|| {
                let (mean, log_std, value) = self.net.forward(&tensor2(&x, n, o));
                let act = &mean + log_std.exp() * mean.randn_like();
                let logp = gaussian_log_prob(&act, &mean, &log_std);
                (to_vec(&act), to_vec(&logp), to_vec(&value))
            });
            for (j, (dst, x)) in actions.iter_mut().zip(&act).enumerate() {
                *dst = x.clamp(spec.action.low[j % a], spec.action.high[j % a]);
            }
            self.timings[2] += t0.elapsed().as_secs_f64();
            let t1 = Instant::now();
            let out = self.batch.step(&actions)?;
            self.timings[1] += t1.elapsed().as_secs_f64();
            let t2 = Instant::now();
            let mut rew = out.reward[..n].to_vec();
            let ended: Vec<bool> = (0..n).map(|i| out.terminated[i] || out.truncated[i]).collect();
            let truncated_rows: Vec<usize> = (0..n).filter(|&i| out.truncated[i] && !out.terminated[i] && out.has_final[i]).collect();
            for i in 0..n {
                if ended[i] {
                    self.episodes += 1;
                    let row = EpisodeRow {
                        global_step: self.global_step + ((step + 1) * n) as u64,
                        env: i as u32,
                        episode_return: out.episode_return[i],
                        length: out.episode_length[i],
                    };
                    self.recent.push_back((row.episode_return, row.length));
                    if self.recent.len() > cfg.return_window {
                        self.recent.pop_front();
                    }
                    self.new_episodes.push(row);
                }
            }
            if !truncated_rows.is_empty() {
                let mut fin = Vec::with_capacity(truncated_rows.len() * o);
                for &i in &truncated_rows {
                    fin.extend_from_slice(&out.final_obs[i * o..(i + 1) * o]);
                }
                let fin = normalized(&self.obs_rms, &cfg, &fin);
                let v = tch::no_grad(|| to_vec(&self.net.value(&tensor2(&fin, truncated_rows.len(), o))));
                for (j, &i) in truncated_rows.iter().enumerate() {
                    b_next[step * n + i] = v[j];
                }
            }
            if rew.iter().any(|r| !r.is_finite()) {
                return Err(Error::Internal(format!("non-finite reward from {} at step {}", spec.id, self.global_step)));
            }
            if cfg.norm_reward {
                self.reward_scaler.scale(&mut rew, &ended, cfg.reward_clip);
            }
            b_obs.extend_from_slice(&x);
            b_act.extend_from_slice(&act);
            b_logp.extend_from_slice(&logp);
            b_val.extend_from_slice(&val);
            b_rew.extend_from_slice(&rew);
            b_term.extend_from_slice(&out.terminated[..n]);
            b_end.extend_from_slice(&ended);
            self.obs.copy_from_slice(&out.obs[..n * o]);
            if cfg.norm_obs {
                self.obs_rms.update(&self.obs);
            }
            self.timings[2] += t2.elapsed().as_secs_f64();
        }
        self.global_step += len as u64;
        let t3 = Instant::now();
        // Bootstrap values: the next row's value within an episode; V(final obs) for truncated
        // rows (filled above); V(current obs) after the last step.
        let last = self.normalized(&self.obs);
        let last_v = tch::no_grad(|| to_vec(&self.net.value(&tensor2(&last, n, o))));
        for step in 0..t_len {
            for i in 0..n {
                let k = step * n + i;
                if !b_end[k] {
                    b_next[k] = if step + 1 < t_len { b_val[k + n] } else { last_v[i] };
                }
            }
        }
        let gae = GaeInput { num_envs: n, rewards: &b_rew, values: &b_val, next_values: &b_next, terminated: &b_term, ended: &b_end };
        let (adv, ret) = compute_gae(&gae, cfg.gamma as f32, cfg.gae_lambda as f32);
        let ev = explained_variance(&b_val, &ret);

        let obs_t = tensor2(&b_obs, len, o);
        let act_t = tensor2(&b_act, len, a);
        let (logp_t, val_t, adv_t, ret_t) =
            (Tensor::from_slice(&b_logp), Tensor::from_slice(&b_val), Tensor::from_slice(&adv), Tensor::from_slice(&ret));
        let mb = cfg.minibatch_size();
        let epochs = if cfg.algo == Algo::Ppo { cfg.update_epochs } else { 1 };
        let mut sums = [0.0f64; 5];
        let mut count = 0usize;
        'epochs: for _ in 0..epochs {
            let perm = if cfg.algo == Algo::Ppo { Tensor::randperm(len as i64, (Kind::Int64, tch::Device::Cpu)) } else { Tensor::arange(len as i64, (Kind::Int64, tch::Device::Cpu)) };
            let mut epoch_kl = 0.0;
            let mut epoch_n = 0usize;
            for start in (0..len).step_by(mb) {
                let end = (start + mb).min(len);
                if end - start < 2 && len >= 2 {
                    continue;
                }
                let idx = perm.narrow(0, start as i64, (end - start) as i64);
                let (mean, log_std, value) = self.net.forward(&obs_t.index_select(0, &idx));
                let new_logp = gaussian_log_prob(&act_t.index_select(0, &idx), &mean, &log_std);
                let entropy = gaussian_entropy(&log_std);
                let x = LossInput {
                    new_log_prob: &new_logp,
                    entropy: &entropy,
                    new_value: &value,
                    old_log_prob: &logp_t.index_select(0, &idx),
                    old_value: &val_t.index_select(0, &idx),
                    advantages: &adv_t.index_select(0, &idx),
                    returns: &ret_t.index_select(0, &idx),
                };
                let loss = match cfg.algo {
                    Algo::Ppo => ppo_loss(&x, PpoCoefs { clip: cfg.clip_coef, clip_vloss: cfg.clip_vloss, ent: cfg.ent_coef, vf: cfg.vf_coef, norm_adv: cfg.norm_adv }),
                    Algo::A2c => a2c_loss(&x, cfg.ent_coef, cfg.vf_coef, cfg.norm_adv),
                };
                let total = loss.total.double_value(&[]);
                if !total.is_finite() {
                    return Err(Error::Internal(format!("non-finite loss at step {} (policy {}, value {})", self.global_step, loss.policy, loss.value)));
                }
                self.opt.zero_grad();
                loss.total.backward();
                self.opt.clip_grad_norm(cfg.max_grad_norm);
                self.opt.step();
                for (s, v) in sums.iter_mut().zip([loss.policy, loss.value, loss.entropy, loss.approx_kl, loss.clip_fraction]) {
                    *s += v;
                }
                count += 1;
                epoch_kl += loss.approx_kl;
                epoch_n += 1;
            }
            if let Some(kl) = cfg.target_kl {
                if epoch_n > 0 && epoch_kl / epoch_n as f64 > kl {
                    break 'epochs;
                }
            }
        }
        self.timings[3] += t3.elapsed().as_secs_f64();
        let elapsed = start.elapsed().as_secs_f64();
        self.timings[0] += elapsed;
        self.iteration += 1;
        let c = count.max(1) as f64;
        let action_std = tch::no_grad(|| self.net.forward(&obs_t.narrow(0, 0, 1)).1.exp().mean(Kind::Float).double_value(&[]));
        Ok(IterationMetrics {
            iteration: self.iteration,
            global_step: self.global_step,
            time_s: self.timings[0],
            steps_per_s: len as f64 / elapsed,
            episodes: self.episodes,
            mean_return: self.mean_recent_return(),
            mean_length: if self.recent.is_empty() { f64::NAN } else { self.recent.iter().map(|r| f64::from(r.1)).sum::<f64>() / self.recent.len() as f64 },
            learning_rate: lr,
            policy_loss: sums[0] / c,
            value_loss: sums[1] / c,
            entropy: sums[2] / c,
            approx_kl: sums[3] / c,
            clip_fraction: sums[4] / c,
            explained_variance: ev,
            action_std,
            sim_s: self.timings[1],
            act_s: self.timings[2],
            learn_s: self.timings[3],
        })
    }

    /// Writes the weights and checkpoint.json atomically: the weights go to a new file first,
    /// then checkpoint.json is replaced (rename) to point at them, then older weight files are
    /// removed. A crash at any point leaves a checkpoint.json whose weights exist.
    ///
    /// # Errors
    /// I/O and libtorch errors.
    pub fn save_checkpoint(&self) -> Result<()> {
        let name = format!("weights-{:06}.safetensors", self.iteration);
        let tmp = self.dir.join(format!(".{name}.tmp.safetensors"));
        self.net.vs.save(&tmp).map_err(torch_err)?;
        std::fs::File::open(&tmp).and_then(|f| f.sync_all()).map_err(io_at(&tmp))?;
        std::fs::rename(&tmp, self.dir.join(&name)).map_err(io_at(&tmp))?;
        let state = CheckpointState {
            iteration: self.iteration,
            global_step: self.global_step,
            weights: name.clone(),
            obs_rms: self.obs_rms.clone(),
            reward_scaler: self.reward_scaler.clone(),
            episodes: self.episodes,
            recent: self.recent.iter().copied().collect(),
            timings: self.timings,
        };
        write_atomic(&self.dir.join("checkpoint.json"), serde_json::to_string_pretty(&state).expect("serialises").as_bytes())?;
        for entry in std::fs::read_dir(&self.dir).map_err(io_at(&self.dir))? {
            let p = entry.map_err(io_at(&self.dir))?.file_name().to_string_lossy().to_string();
            if p.starts_with("weights-") && p.ends_with(".safetensors") && p != name {
                let _ = std::fs::remove_file(self.dir.join(p));
            }
        }
        Ok(())
    }

    /// Writes the final policy: policy.safetensors and policy.json (the network's shape and the
    /// observation statistics), each atomically.
    ///
    /// # Errors
    /// I/O and libtorch errors.
    pub fn save_policy(&self) -> Result<()> {
        let tmp = self.dir.join(".policy.tmp.safetensors");
        self.net.vs.save(&tmp).map_err(torch_err)?;
        std::fs::rename(&tmp, self.dir.join("policy.safetensors")).map_err(io_at(&tmp))?;
        let meta = super::policy::PolicyFile {
            net: self.net.spec().clone(),
            obs_rms: self.info.train.norm_obs.then(|| self.obs_rms.clone()),
            obs_clip: self.info.train.obs_clip,
            weights: "policy.safetensors".into(),
            global_step: self.global_step,
        };
        write_atomic(&self.dir.join("policy.json"), serde_json::to_string_pretty(&meta).expect("serialises").as_bytes())
    }
}

fn normalized(rms: &RunningMeanStd, cfg: &super::TrainConfig, rows: &[f32]) -> Vec<f32> {
    let mut x = rows.to_vec();
    if cfg.norm_obs {
        rms.normalize(&mut x, cfg.obs_clip);
    }
    x
}

/// Reads a JSON file into `T`.
///
/// # Errors
/// I/O errors; parse errors as [`Error::InvalidArgument`] naming the file.
pub fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::InvalidArgument(format!("reading {}: {e}", path.display())))?;
    serde_json::from_str(&text).map_err(|e| Error::InvalidArgument(format!("parsing {}: {e}", path.display())))
}
