//! SAC's networks (after CleanRL's sac_continuous_action): the tanh-squashed Gaussian actor
//! with its log-probability (the tanh Jacobian correction in a numerically stable form), the soft
//! Q network and the twin critics, and the soft (Polyak) update of target networks.

use tch::nn::{self, Module};
use tch::{Kind, Tensor};

use crate::{Error, Result};

/// Lower bound of the actor's log σ (CleanRL's LOG_STD_MIN).
pub const LOG_STD_MIN: f64 = -5.0;
/// Upper bound of the actor's log σ (CleanRL's LOG_STD_MAX).
pub const LOG_STD_MAX: f64 = 2.0;

/// Linear layers of an MLP from `input` through `hidden`, named `{name}{j}` under `p`
/// (PyTorch's default initialisation, as CleanRL), and the last width.
pub(super) fn mlp(p: &nn::Path<'_>, name: &str, input: usize, hidden: &[usize]) -> (Vec<nn::Linear>, i64) {
    let mut layers = Vec::new();
    let mut last = input as i64;
    for (j, &h) in hidden.iter().enumerate() {
        layers.push(nn::linear(p / format!("{name}{j}"), last, h as i64, Default::default()));
        last = h as i64;
    }
    (layers, last)
}

/// The hidden layers with ReLU after each.
pub(super) fn relu_trunk(layers: &[nn::Linear], x: &Tensor) -> Tensor {
    layers.iter().fold(x.shallow_clone(), |h, l| l.forward(&h).relu())
}

/// log p(a) of a = tanh(u) · scale + bias with u ~ N(mean, σ²), summed over the action
/// dimensions: log N(u) − log scale − log(1 − tanh² u), the last term in the stable form
/// 2 (ln 2 − u − softplus(−2u)). Tensors broadcast ([B, A] or [A]); keeps the input's kind.
pub fn squashed_log_prob(u: &Tensor, mean: &Tensor, log_std: &Tensor, scale: &Tensor) -> Tensor {
    let ln2pi = (2.0 * std::f64::consts::PI).ln();
    let gaussian = ((u - mean) / log_std.exp()).pow_tensor_scalar(2) * -0.5 - log_std - 0.5 * ln2pi;
    let log_jacobian = scale.log() + (-u - (u * -2.0).softplus() + std::f64::consts::LN_2) * 2.0;
    (gaussian - log_jacobian).sum_dim_intlist(-1, false, None::<Kind>)
}

/// The policy: an MLP to a mean and a log σ per action dimension (log σ squashed by tanh into
/// [`LOG_STD_MIN`, `LOG_STD_MAX`], as CleanRL), a Gaussian sample u, the action
/// tanh(u) · scale + bias inside the env's bounds.
pub struct SquashedGaussianActor {
    trunk: Vec<nn::Linear>,
    mean_head: nn::Linear,
    log_std_head: nn::Linear,
    /// (high − low) / 2 [A].
    scale: Tensor,
    /// (high + low) / 2 [A].
    bias: Tensor,
}

impl SquashedGaussianActor {
    /// Fresh layers under `p` for observations of `obs_dim` and actions bounded by `low` and
    /// `high` (finite, low < high).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on bounds of different lengths, infinite, or empty.
    pub fn new(p: &nn::Path<'_>, obs_dim: usize, hidden: &[usize], low: &[f32], high: &[f32]) -> Result<Self> {
        let bounded =
            low.len() == high.len() && low.iter().zip(high).all(|(l, h)| l.is_finite() && h.is_finite() && l < h);
        if !bounded || low.is_empty() {
            return Err(Error::InvalidArgument(format!(
                "SAC needs finite action bounds with low < high, got low {low:?}, high {high:?}"
            )));
        }
        let (trunk, width) = mlp(p, "actor", obs_dim, hidden);
        let act_dim = low.len() as i64;
        let mean_head = nn::linear(p / "mean", width, act_dim, Default::default());
        let log_std_head = nn::linear(p / "log_std", width, act_dim, Default::default());
        let scale: Vec<f32> = low.iter().zip(high).map(|(l, h)| (h - l) / 2.0).collect();
        let bias: Vec<f32> = low.iter().zip(high).map(|(l, h)| (h + l) / 2.0).collect();
        Ok(SquashedGaussianActor {
            trunk,
            mean_head,
            log_std_head,
            scale: Tensor::from_slice(&scale),
            bias: Tensor::from_slice(&bias),
        })
    }

    /// (mean, log σ) of u for observations [B, O], log σ within [`LOG_STD_MIN`, `LOG_STD_MAX`].
    pub fn forward(&self, obs: &Tensor) -> (Tensor, Tensor) {
        let h = relu_trunk(&self.trunk, obs);
        let squashed = self.log_std_head.forward(&h).tanh();
        let log_std = (squashed + 1.0) * (0.5 * (LOG_STD_MAX - LOG_STD_MIN)) + LOG_STD_MIN;
        (self.mean_head.forward(&h), log_std)
    }

    /// (action [B, A], log π(action|s) [B]) with u = mean + σ · `noise` (noise [B, A] of
    /// standard normals; gradients flow through the reparameterisation).
    pub fn sample_with_noise(&self, obs: &Tensor, noise: &Tensor) -> (Tensor, Tensor) {
        let (mean, log_std) = self.forward(obs);
        let u = &mean + log_std.exp() * noise;
        let log_prob = squashed_log_prob(&u, &mean, &log_std, &self.scale);
        (u.tanh() * &self.scale + &self.bias, log_prob)
    }

    /// Action size.
    pub fn act_dim(&self) -> i64 {
        self.scale.size()[0]
    }

    /// The action of the mean, tanh(mean) · scale + bias [B, A] (for evaluation).
    pub fn mean_action(&self, obs: &Tensor) -> Tensor {
        self.forward(obs).0.tanh() * &self.scale + &self.bias
    }
}

/// A soft Q network: an MLP (ReLU) on the concatenated observation and action to one value.
pub struct QNet {
    trunk: Vec<nn::Linear>,
    head: nn::Linear,
}

impl QNet {
    /// Fresh layers under `p`.
    pub fn new(p: &nn::Path<'_>, obs_dim: usize, act_dim: usize, hidden: &[usize]) -> QNet {
        let (trunk, width) = mlp(p, "q", obs_dim + act_dim, hidden);
        QNet { trunk, head: nn::linear(p / "out", width, 1, Default::default()) }
    }

    /// Q(s, a) [B] for observations [B, O] and actions [B, A].
    pub fn forward(&self, obs: &Tensor, action: &Tensor) -> Tensor {
        self.head.forward(&relu_trunk(&self.trunk, &Tensor::cat(&[obs, action], 1))).squeeze_dim(-1)
    }
}

/// The two critics, under `q1` and `q2` of one variable store.
pub struct TwinQ {
    /// The first critic.
    pub q1: QNet,
    /// The second critic.
    pub q2: QNet,
}

impl TwinQ {
    /// Fresh critics under `p / "q1"` and `p / "q2"`.
    pub fn new(p: &nn::Path<'_>, obs_dim: usize, act_dim: usize, hidden: &[usize]) -> TwinQ {
        TwinQ {
            q1: QNet::new(&(p / "q1"), obs_dim, act_dim, hidden),
            q2: QNet::new(&(p / "q2"), obs_dim, act_dim, hidden),
        }
    }

    /// min(Q1, Q2)(s, a) [B].
    pub fn min(&self, obs: &Tensor, action: &Tensor) -> Tensor {
        self.q1.forward(obs, action).minimum(&self.q2.forward(obs, action))
    }
}

/// θ′ ← τ θ + (1 − τ) θ′ for every variable of `target`, θ the variable of the same name in
/// `source`.
///
/// # Errors
/// [`Error::Internal`] when `source` lacks one of the target's variables or its shape differs.
pub fn soft_update(target: &nn::VarStore, source: &nn::VarStore, tau: f64) -> Result<()> {
    let sources = source.variables();
    for (name, mut t) in target.variables() {
        let s = sources.get(name.as_str()).filter(|s| s.size() == t.size()).ok_or_else(|| {
            Error::Internal(format!("soft update: no source variable {name} of shape {:?}", t.size()))
        })?;
        tch::no_grad(|| {
            let blended = s * tau + &t * (1.0 - tau);
            t.copy_(&blended);
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use tch::Device;

    use super::*;

    fn vector(t: &Tensor) -> Vec<f64> {
        Vec::<f64>::try_from(t.to_kind(Kind::Double).flatten(0, -1)).unwrap()
    }

    fn normal_density(u: f64, mean: f64, std: f64) -> f64 {
        (-0.5 * ((u - mean) / std).powi(2)).exp() / (std * (2.0 * std::f64::consts::PI).sqrt())
    }

    /// A var store holding one 2 → 1 linear layer with the given weights and bias.
    fn tiny(weight: [f32; 2], bias: f32) -> nn::VarStore {
        let vs = nn::VarStore::new(Device::Cpu);
        let _ = nn::linear(vs.root() / "l", 2, 1, Default::default());
        let vars = vs.variables();
        tch::no_grad(|| {
            vars["l.weight"].shallow_clone().copy_(&Tensor::from_slice(&weight).view([1, 2]));
            vars["l.bias"].shallow_clone().copy_(&Tensor::from_slice(&[bias]));
        });
        vs
    }

    fn weights(vs: &nn::VarStore) -> Vec<f64> {
        let vars = vs.variables();
        [vector(&vars["l.weight"]), vector(&vars["l.bias"])].concat()
    }

    #[test]
    fn soft_update_is_tau_theta_plus_one_minus_tau_theta_target() {
        let source = tiny([1.0, 2.0], 4.0);
        let target = tiny([0.0, -8.0], 8.0);
        // Dyadic values and τ = 1/4: every step is exact in f32.
        soft_update(&target, &source, 0.25).unwrap();
        assert_eq!(weights(&target), [0.25, -5.5, 7.0]);
        for _ in 0..3 {
            soft_update(&target, &source, 0.25).unwrap();
        }
        // After k steps θ′ = θ + (1 − τ)^k (θ′₀ − θ).
        let k4 = 0.75f64.powi(4);
        assert_eq!(weights(&target), [1.0 - k4, 2.0 - 10.0 * k4, 4.0 + 4.0 * k4]);
        assert_eq!(weights(&source), [1.0, 2.0, 4.0], "the source is left alone");

        let other = nn::VarStore::new(Device::Cpu);
        let _ = nn::linear(other.root() / "m", 2, 1, Default::default());
        assert!(matches!(soft_update(&target, &other, 0.5), Err(Error::Internal(_))));
    }

    /// 1-D, mean 0.3, σ 0.8: the density of a = s·tanh(u) + b integrates to 1 over (b − s, b + s)
    /// (midpoint rule), for the unit and a wider box.
    #[test]
    fn the_squashed_density_integrates_to_one_over_the_action_box() {
        let (mean, log_std) = (Tensor::from_slice(&[0.3f64]), Tensor::from_slice(&[0.8f64.ln()]));
        for (scale, bias) in [(1.0f64, 0.0f64), (2.0, 0.5)] {
            let m = 200_000;
            let h = 2.0 * scale / m as f64;
            let a: Vec<f64> = (0..m).map(|j| bias - scale + (j as f64 + 0.5) * h).collect();
            let u = ((Tensor::from_slice(&a) - bias) / scale).atanh().view([m as i64, 1]);
            let log_p = squashed_log_prob(&u, &mean, &log_std, &Tensor::from_slice(&[scale]));
            let integral: f64 = vector(&log_p.exp()).iter().sum::<f64>() * h;
            assert!((integral - 1.0).abs() < 1e-4, "scale {scale}: ∫ p(a) da = {integral}");
        }
    }

    #[test]
    fn the_squashed_density_is_the_gaussian_over_the_tanh_jacobian() {
        let (mean, std) = (-0.4f64, 1.3f64);
        let us = [-3.0, -0.5, 0.0, 1.2, 2.5];
        let u = Tensor::from_slice(&us).view([5, 1]);
        let log_p = squashed_log_prob(
            &u,
            &Tensor::from_slice(&[mean]),
            &Tensor::from_slice(&[std.ln()]),
            &Tensor::from_slice(&[1.0f64]),
        );
        for (&u, lp) in us.iter().zip(vector(&log_p)) {
            let closed = normal_density(u, mean, std) / (1.0 - u.tanh().powi(2));
            assert!((lp.exp() / closed - 1.0).abs() < 1e-12, "u {u}: {} vs {closed}", lp.exp());
        }
        // Far out, where 1 − tanh²u underflows in f32, the stable form stays finite.
        let far = squashed_log_prob(
            &Tensor::from_slice(&[20.0f32]),
            &Tensor::from_slice(&[0.0f32]),
            &Tensor::from_slice(&[0.0f32]),
            &Tensor::from_slice(&[1.0f32]),
        );
        let expected = -200.0 - 0.5 * (2.0 * std::f64::consts::PI).ln() - 2.0 * (std::f64::consts::LN_2 - 20.0);
        assert!((far.double_value(&[]) - expected).abs() < 1e-3, "{far}");
    }

    #[test]
    fn the_actor_samples_inside_the_bounds_with_the_squashed_log_prob_summed_over_dimensions() {
        let vs = nn::VarStore::new(Device::Cpu);
        let actor = SquashedGaussianActor::new(&vs.root(), 3, &[8], &[-1.0, 0.0], &[1.0, 4.0]).unwrap();
        let obs = Tensor::randn([64, 3], (Kind::Float, Device::Cpu));
        let noise = Tensor::randn([64, 2], (Kind::Float, Device::Cpu)) * 3.0;
        let (action, log_prob) = actor.sample_with_noise(&obs, &noise);
        let a = vector(&action);
        assert!(a.chunks(2).all(|r| (-1.0..=1.0).contains(&r[0]) && (0.0..=4.0).contains(&r[1])));
        let (mean, log_std) = actor.forward(&obs);
        let ls = vector(&log_std);
        assert!(ls.iter().all(|&l| (LOG_STD_MIN..=LOG_STD_MAX).contains(&l)));
        let u = &mean + log_std.exp() * &noise;
        let scale = Tensor::from_slice(&[1.0f32, 2.0]);
        let per_dim: Vec<Tensor> = (0..2)
            .map(|d| {
                squashed_log_prob(
                    &u.narrow(1, d, 1),
                    &mean.narrow(1, d, 1),
                    &log_std.narrow(1, d, 1),
                    &scale.narrow(0, d, 1),
                )
            })
            .collect();
        let summed = vector(&(&per_dim[0] + &per_dim[1]));
        for (x, y) in vector(&log_prob).iter().zip(summed) {
            assert!((x - y).abs() < 1e-4, "{x} vs {y}");
        }
        assert!(SquashedGaussianActor::new(&vs.root(), 3, &[8], &[-1.0], &[f32::INFINITY]).is_err());
    }
}
