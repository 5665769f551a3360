//! Running normalisation of observations and rewards, as Gymnasium's NormalizeObservation and
//! NormalizeReward wrappers do it (Chan et al.'s parallel mean/variance update), kept with the
//! checkpoint so a trained policy sees the same scaling at evaluation.

use serde::{Deserialize, Serialize};

use super::config::TrainConfig;

/// Running mean and variance per component.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    /// Mean per component.
    pub mean: Vec<f64>,
    /// Population variance per component.
    pub var: Vec<f64>,
    /// Samples seen (starts at 1e-4, as Gymnasium, so the first update dominates).
    pub count: f64,
}

impl RunningMeanStd {
    /// Zero mean, unit variance, of `dim` components.
    pub fn new(dim: usize) -> RunningMeanStd {
        RunningMeanStd { mean: vec![0.0; dim], var: vec![1.0; dim], count: 1e-4 }
    }

    /// Folds in a batch of rows (`rows.len()` a multiple of the dimension).
    pub fn update(&mut self, rows: &[f32]) {
        let d = self.mean.len();
        self.update_with(rows.len() / d, |r, j| rows[r * d + j]);
    }

    /// Folds in `n` rows whose component j of row r is `value(r, j)`, without allocating: per
    /// component, the batch mean and variance (summed in row order), then Chan et al.'s merge.
    fn update_with(&mut self, n: usize, value: impl Fn(usize, usize) -> f32) {
        if n == 0 {
            return;
        }
        let (na, nb) = (self.count, n as f64);
        let tot = na + nb;
        for j in 0..self.mean.len() {
            let mut bm = 0.0f64;
            for r in 0..n {
                bm += f64::from(value(r, j));
            }
            bm /= nb;
            let mut bv = 0.0f64;
            for r in 0..n {
                bv += (f64::from(value(r, j)) - bm).powi(2);
            }
            bv /= nb;
            let delta = bm - self.mean[j];
            let m2 = self.var[j] * na + bv * nb + delta * delta * na * nb / tot;
            self.mean[j] += delta * nb / tot;
            self.var[j] = m2 / tot;
        }
        self.count = tot;
    }

    /// (x − mean) / sqrt(var + 1e-8), clipped to ±clip, in place on rows.
    pub fn normalize(&self, rows: &mut [f32], clip: f64) {
        let d = self.mean.len();
        for r in rows.chunks_exact_mut(d) {
            for ((x, m), v) in r.iter_mut().zip(&self.mean).zip(&self.var) {
                *x = ((f64::from(*x) - m) / (v + 1e-8).sqrt()).clamp(-clip, clip) as f32;
            }
        }
    }
}

/// Reward scaling by the running standard deviation of each env's discounted return.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RewardScaler {
    /// Statistics of the discounted return.
    pub stats: RunningMeanStd,
    /// Discounted return so far, per env.
    pub returns: Vec<f64>,
    /// γ.
    pub gamma: f64,
}

impl RewardScaler {
    /// For `num_envs` envs and discount `gamma`.
    pub fn new(num_envs: usize, gamma: f64) -> RewardScaler {
        RewardScaler { stats: RunningMeanStd::new(1), returns: vec![0.0; num_envs], gamma }
    }

    /// Scales one step's rewards in place (one per env); an env whose episode ended at this
    /// step (`terminated[i] || truncated[i]`) restarts its return afterwards.
    pub fn scale(&mut self, rewards: &mut [f32], terminated: &[bool], truncated: &[bool], clip: f64) {
        for (g, &r) in self.returns.iter_mut().zip(rewards.iter()) {
            *g = *g * self.gamma + f64::from(r);
        }
        let returns = &self.returns;
        self.stats.update_with(rewards.len(), |i, _| returns[i] as f32);
        let std = (self.stats.var[0] + 1e-8).sqrt();
        for (i, r) in rewards.iter_mut().enumerate() {
            *r = (f64::from(*r) / std).clamp(-clip, clip) as f32;
            if terminated[i] || truncated[i] {
                self.returns[i] = 0.0;
            }
        }
    }
}

/// The trainer's two normalisers with the trainer config's switches and clips: what a rollout
/// applies to the observations it stores and the rewards it learns from.
#[derive(Clone, Debug, PartialEq)]
pub struct Normalizers {
    /// Observation statistics (updated only with `norm_obs`).
    pub obs: RunningMeanStd,
    /// Reward scaler (used only with `norm_reward`).
    pub reward: RewardScaler,
    norm_obs: bool,
    obs_clip: f64,
    norm_reward: bool,
    reward_clip: f64,
}

impl Normalizers {
    /// Fresh statistics for `obs_dim` observations and `num_envs` envs.
    pub fn new(cfg: &TrainConfig, obs_dim: usize, num_envs: usize) -> Normalizers {
        Normalizers {
            obs: RunningMeanStd::new(obs_dim),
            reward: RewardScaler::new(num_envs, cfg.gamma),
            norm_obs: cfg.norm_obs,
            obs_clip: cfg.obs_clip,
            norm_reward: cfg.norm_reward,
            reward_clip: cfg.reward_clip,
        }
    }

    /// Folds observation rows into the statistics (with `norm_obs`).
    pub fn observe(&mut self, rows: &[f32]) {
        if self.norm_obs {
            self.obs.update(rows);
        }
    }

    /// Normalises observation rows in place (with `norm_obs`; else leaves them).
    pub fn normalize_obs(&self, rows: &mut [f32]) {
        if self.norm_obs {
            self.obs.normalize(rows, self.obs_clip);
        }
    }

    /// Scales one step's rewards in place (with `norm_reward`; else leaves them).
    pub fn scale_rewards(&mut self, rewards: &mut [f32], terminated: &[bool], truncated: &[bool]) {
        if self.norm_reward {
            self.reward.scale(rewards, terminated, truncated, self.reward_clip);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_stats_equal_the_batch_statistics() {
        let data: Vec<f32> = (0..200).map(|i| ((i * 37) % 101) as f32 * 0.1 - 3.0).collect();
        let mut rms = RunningMeanStd::new(2);
        for chunk in data.chunks(14) {
            rms.update(chunk);
        }
        for j in 0..2 {
            let col: Vec<f64> = data.iter().skip(j).step_by(2).map(|&x| f64::from(x)).collect();
            let m = col.iter().sum::<f64>() / col.len() as f64;
            let v = col.iter().map(|x| (x - m).powi(2)).sum::<f64>() / col.len() as f64;
            assert!((rms.mean[j] - m).abs() < 1e-4, "{} vs {m}", rms.mean[j]);
            assert!((rms.var[j] - v).abs() < 1e-3, "{} vs {v}", rms.var[j]);
        }
    }

    #[test]
    fn normalised_rows_have_zero_mean_and_unit_variance_and_respect_the_clip() {
        let mut rms = RunningMeanStd::new(1);
        let data: Vec<f32> = (0..1000).map(|i| 5.0 + (i % 10) as f32).collect();
        rms.update(&data);
        let mut x = data.clone();
        rms.normalize(&mut x, 10.0);
        let m = x.iter().map(|&v| f64::from(v)).sum::<f64>() / 1000.0;
        let v = x.iter().map(|&v| (f64::from(v) - m).powi(2)).sum::<f64>() / 1000.0;
        assert!(m.abs() < 1e-4 && (v - 1.0).abs() < 1e-3);
        let mut far = [1e6f32];
        rms.normalize(&mut far, 10.0);
        assert_eq!(far[0], 10.0);
    }

    #[test]
    fn reward_scaling_divides_by_the_return_std_and_restarts_ended_envs() {
        let mut scaler = RewardScaler::new(3, 0.5);
        let mut r = [2.0f32, 2.0, 2.0];
        scaler.scale(&mut r, &[false, true, false], &[false, false, true], 10.0);
        assert_eq!(scaler.returns, [2.0, 0.0, 0.0], "terminated and truncated envs restart");
        // Three equal returns after the prior (mean 0, var 1, count 1e-4): variance ≈ 1.7e-4,
        // so 2 / std ≈ 155 hits the clip.
        assert_eq!(r, [10.0; 3]);
        scaler.scale(&mut r, &[false; 3], &[false; 3], 1e9);
        assert_eq!(scaler.returns, [11.0, 10.0, 10.0]);
    }

    #[test]
    fn normalizers_leave_what_the_config_switches_off() {
        let cfg = TrainConfig { norm_obs: false, norm_reward: false, ..TrainConfig::default() };
        let mut norm = Normalizers::new(&cfg, 2, 1);
        let mut obs = [5.0f32, -7.0];
        norm.observe(&obs);
        norm.normalize_obs(&mut obs);
        let mut rew = [3.0f32];
        norm.scale_rewards(&mut rew, &[false], &[false]);
        assert_eq!((obs, rew), ([5.0, -7.0], [3.0]));
        assert_eq!(norm.obs, RunningMeanStd::new(2));
    }
}
