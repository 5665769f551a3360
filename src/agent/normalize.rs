//! Running normalisation of observations and rewards, as Gymnasium's NormalizeObservation and
//! NormalizeReward wrappers do it (Chan et al.'s parallel mean/variance update), kept with the
//! checkpoint so a trained policy sees the same scaling at evaluation.

use serde::{Deserialize, Serialize};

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
        let n = rows.len() / d;
        if n == 0 {
            return;
        }
        let mut bm = vec![0.0f64; d];
        for r in rows.chunks_exact(d) {
            for (m, &x) in bm.iter_mut().zip(r) {
                *m += f64::from(x);
            }
        }
        bm.iter_mut().for_each(|m| *m /= n as f64);
        let mut bv = vec![0.0f64; d];
        for r in rows.chunks_exact(d) {
            for ((v, &x), m) in bv.iter_mut().zip(r).zip(&bm) {
                *v += (f64::from(x) - m).powi(2);
            }
        }
        bv.iter_mut().for_each(|v| *v /= n as f64);
        let (na, nb) = (self.count, n as f64);
        let tot = na + nb;
        for j in 0..d {
            let delta = bm[j] - self.mean[j];
            let m2 = self.var[j] * na + bv[j] * nb + delta * delta * na * nb / tot;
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

    /// Scales one step's rewards in place; `ended[i]` restarts env i's return after this step.
    pub fn scale(&mut self, rewards: &mut [f32], ended: &[bool], clip: f64) {
        let mut g = Vec::with_capacity(rewards.len());
        for (i, &r) in rewards.iter().enumerate() {
            self.returns[i] = self.returns[i] * self.gamma + f64::from(r);
            g.push(self.returns[i] as f32);
        }
        self.stats.update(&g);
        let std = (self.stats.var[0] + 1e-8).sqrt();
        for (i, r) in rewards.iter_mut().enumerate() {
            *r = (f64::from(*r) / std).clamp(-clip, clip) as f32;
            if ended[i] {
                self.returns[i] = 0.0;
            }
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
}
