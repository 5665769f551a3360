//! DDPG's and TD3's networks (after CleanRL's ddpg_ and td3_continuous_action): the
//! deterministic actor μ(s), a ReLU MLP with a tanh output scaled and shifted to the action
//! bounds (CleanRL's `action_scale` and `action_bias`), and one or two Q critics on (s, a)
//! ([`QNet`], SAC's). The learner is [`super::td3`].

use tch::nn::{self, Module};
use tch::Tensor;

use super::sac_net::{mlp, relu_trunk, QNet};
use crate::{Error, Result};

/// The policy: an MLP (ReLU) to one value per action dimension, a = tanh(·) · scale + bias,
/// inside the env's bounds.
pub struct DeterministicActor {
    trunk: Vec<nn::Linear>,
    mu: nn::Linear,
    /// (high − low) / 2 [A].
    scale: Tensor,
    /// (high + low) / 2 [A].
    bias: Tensor,
    low: Tensor,
    high: Tensor,
}

impl DeterministicActor {
    /// Fresh layers under `p` (`actor0`, `actor1`, …, `mu`) for observations of `obs_dim` and
    /// actions bounded by `low` and `high`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on bounds of different lengths, infinite, empty, or with
    /// low ≥ high.
    pub fn new(p: &nn::Path<'_>, obs_dim: usize, hidden: &[usize], low: &[f32], high: &[f32]) -> Result<Self> {
        let bounded =
            low.len() == high.len() && low.iter().zip(high).all(|(l, h)| l.is_finite() && h.is_finite() && l < h);
        if !bounded || low.is_empty() {
            return Err(Error::InvalidArgument(format!(
                "DDPG/TD3 need finite action bounds with low < high, got low {low:?}, high {high:?}"
            )));
        }
        let (trunk, width) = mlp(p, "actor", obs_dim, hidden);
        let mu = nn::linear(p / "mu", width, low.len() as i64, Default::default());
        let scale: Vec<f32> = low.iter().zip(high).map(|(l, h)| (h - l) / 2.0).collect();
        let bias: Vec<f32> = low.iter().zip(high).map(|(l, h)| (h + l) / 2.0).collect();
        Ok(DeterministicActor {
            trunk,
            mu,
            scale: Tensor::from_slice(&scale),
            bias: Tensor::from_slice(&bias),
            low: Tensor::from_slice(low),
            high: Tensor::from_slice(high),
        })
    }

    /// μ(s) = tanh(MLP(s)) · scale + bias [B, A] for observations [B, O].
    pub fn forward(&self, obs: &Tensor) -> Tensor {
        self.mu.forward(&relu_trunk(&self.trunk, obs)).tanh() * &self.scale + &self.bias
    }

    /// `action` [B, A] clipped to the bounds, per dimension.
    pub fn clip(&self, action: &Tensor) -> Tensor {
        action.maximum(&self.low).minimum(&self.high)
    }

    /// The half-range (high − low) / 2 [A] the noises are scaled by.
    pub fn scale(&self) -> &Tensor {
        &self.scale
    }
}

/// DDPG's critic Q1, or TD3's twins Q1 and Q2, under `q1` and `q2` of one variable store.
pub struct Critics {
    /// The first (DDPG's only) critic, the one the actor maximises.
    pub q1: QNet,
    /// TD3's second critic.
    pub q2: Option<QNet>,
}

impl Critics {
    /// Fresh critics under `p / "q1"` and, when `twin`, `p / "q2"`.
    pub fn new(p: &nn::Path<'_>, obs_dim: usize, act_dim: usize, hidden: &[usize], twin: bool) -> Critics {
        Critics {
            q1: QNet::new(&(p / "q1"), obs_dim, act_dim, hidden),
            q2: twin.then(|| QNet::new(&(p / "q2"), obs_dim, act_dim, hidden)),
        }
    }

    /// Q1(s, a), or min(Q1, Q2)(s, a) with twins [B]: the value the TD target uses.
    pub fn value(&self, obs: &Tensor, action: &Tensor) -> Tensor {
        let q1 = self.q1.forward(obs, action);
        match &self.q2 {
            Some(q2) => q1.minimum(&q2.forward(obs, action)),
            None => q1,
        }
    }
}

#[cfg(test)]
mod tests {
    use tch::{Device, Kind};

    use super::*;

    fn vector(t: &Tensor) -> Vec<f64> {
        Vec::<f64>::try_from(t.to_kind(Kind::Double).flatten(0, -1)).unwrap()
    }

    /// Bounds [−1, 1] × [0, 4]; every weight zeroed, the output biases 0.5 and −1: the action is
    /// (tanh 0.5, 2 + 2 tanh(−1)) for any observation; clip bounds each dimension on its own.
    #[test]
    fn the_actor_maps_tanh_onto_each_dimensions_bounds() {
        let vs = nn::VarStore::new(Device::Cpu);
        let actor = DeterministicActor::new(&vs.root(), 3, &[8], &[-1.0, 0.0], &[1.0, 4.0]).unwrap();
        tch::no_grad(|| {
            for (name, mut t) in vs.variables() {
                let _ = t.fill_(0.0);
                if name == "mu.bias" {
                    t.copy_(&Tensor::from_slice(&[0.5f32, -1.0]));
                }
            }
        });
        let a = vector(&actor.forward(&Tensor::randn([4, 3], (Kind::Float, Device::Cpu))));
        let expected = [0.5f64.tanh(), 2.0 + 2.0 * (-1.0f64).tanh()];
        assert!(a.chunks(2).all(|r| (r[0] - expected[0]).abs() < 1e-6 && (r[1] - expected[1]).abs() < 1e-6));
        assert_eq!(vector(actor.scale()), [1.0, 2.0]);
        let clipped = vector(&actor.clip(&Tensor::from_slice(&[-3.0f32, 5.0, 0.5, -0.5]).view([2, 2])));
        assert_eq!(clipped, [-1.0, 4.0, 0.5, 0.0]);
        for (low, high) in [(vec![-1.0], vec![f32::INFINITY]), (vec![1.0], vec![1.0]), (vec![], vec![])] {
            assert!(DeterministicActor::new(&vs.root(), 3, &[8], &low, &high).is_err(), "{low:?} {high:?}");
        }
    }
}
