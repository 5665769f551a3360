//! The Gaussian actor-critic: MLP trunks (separate or shared), a linear mean head, a
//! state-independent log standard deviation, a linear value head. CleanRL's initialisation:
//! orthogonal weights with gain √2 in the trunks, 0.01 on the mean head, 1 on the value head,
//! zero biases.

use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

use super::config::{Activation, TrainConfig};

/// The shape of a network, stored beside its weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetSpec {
    /// Observation size.
    pub obs_dim: usize,
    /// Action size.
    pub act_dim: usize,
    /// Actor (or shared) hidden sizes.
    pub actor_hidden: Vec<usize>,
    /// Critic hidden sizes (unused with a shared trunk).
    pub critic_hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// One trunk for both heads.
    pub shared_trunk: bool,
    /// Initial log σ.
    pub init_log_std: f64,
}

impl NetSpec {
    /// From a trainer config and the env's sizes.
    pub fn new(cfg: &TrainConfig, obs_dim: usize, act_dim: usize) -> NetSpec {
        NetSpec {
            obs_dim,
            act_dim,
            actor_hidden: cfg.actor_hidden.clone(),
            critic_hidden: cfg
                .learner
                .actor_critic()
                .map_or_else(|| cfg.actor_hidden.clone(), |ac| ac.critic_hidden.clone()),
            activation: cfg.activation,
            shared_trunk: cfg.learner.joint_loss().is_some_and(|l| l.shared_trunk),
            init_log_std: cfg.learner.actor_critic().map_or(0.0, |ac| ac.init_log_std),
        }
    }
}

/// Policy and value networks with their variables.
pub struct ActorCritic {
    /// The variables (weights saved in checkpoints).
    pub vs: nn::VarStore,
    spec: NetSpec,
    actor: Vec<nn::Linear>,
    critic: Vec<nn::Linear>,
    mean_head: nn::Linear,
    value_head: nn::Linear,
    log_std: Tensor,
}

fn layer(p: nn::Path<'_>, i: i64, o: i64, gain: f64) -> nn::Linear {
    let cfg =
        nn::LinearConfig { ws_init: nn::Init::Orthogonal { gain }, bs_init: Some(nn::Init::Const(0.0)), bias: true };
    nn::linear(p, i, o, cfg)
}

fn trunk(p: &nn::Path<'_>, name: &str, input: usize, hidden: &[usize]) -> Vec<nn::Linear> {
    let mut layers = Vec::new();
    let mut last = input as i64;
    for (j, &h) in hidden.iter().enumerate() {
        layers.push(layer(p / format!("{name}{j}"), last, h as i64, 2f64.sqrt()));
        last = h as i64;
    }
    layers
}

impl ActorCritic {
    /// Fresh networks on the CPU.
    pub fn new(spec: NetSpec) -> ActorCritic {
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let root = vs.root();
        let actor = trunk(&root, "actor", spec.obs_dim, &spec.actor_hidden);
        let critic =
            if spec.shared_trunk { Vec::new() } else { trunk(&root, "critic", spec.obs_dim, &spec.critic_hidden) };
        let a_out = *spec.actor_hidden.last().unwrap_or(&spec.obs_dim) as i64;
        let c_out = if spec.shared_trunk { a_out } else { *spec.critic_hidden.last().unwrap_or(&spec.obs_dim) as i64 };
        let mean_head = layer(&root / "mean", a_out, spec.act_dim as i64, 0.01);
        let value_head = layer(&root / "value", c_out, 1, 1.0);
        let log_std = root.var("log_std", &[1, spec.act_dim as i64], nn::Init::Const(spec.init_log_std));
        ActorCritic { vs, spec, actor, critic, mean_head, value_head, log_std }
    }

    /// The shape.
    pub fn spec(&self) -> &NetSpec {
        &self.spec
    }

    fn run(&self, layers: &[nn::Linear], x: &Tensor) -> Tensor {
        let mut h = x.shallow_clone();
        for l in layers {
            h = l.forward(&h);
            h = match self.spec.activation {
                Activation::Tanh => h.tanh(),
                Activation::Relu => h.relu(),
            };
        }
        h
    }

    /// (mean, log σ broadcast to the mean's shape, value) for observations [B, O].
    pub fn forward(&self, obs: &Tensor) -> (Tensor, Tensor, Tensor) {
        let a = self.run(&self.actor, obs);
        let mean = self.mean_head.forward(&a);
        let value = if self.spec.shared_trunk {
            self.value_head.forward(&a)
        } else {
            self.value_head.forward(&self.run(&self.critic, obs))
        }
        .squeeze_dim(-1);
        let log_std = self.log_std.expand_as(&mean);
        (mean, log_std, value)
    }

    /// V(s) for observations [B, O].
    pub fn value(&self, obs: &Tensor) -> Tensor {
        self.forward(obs).2
    }

    /// The linear layers in a fixed order: the actor trunk, the mean head, the critic trunk,
    /// the value head (the order of [`ActorCritic::forward_traced`]'s traces).
    pub fn linear_layers(&self) -> Vec<&nn::Linear> {
        let mut layers: Vec<&nn::Linear> = self.actor.iter().collect();
        layers.push(&self.mean_head);
        layers.extend(self.critic.iter());
        layers.push(&self.value_head);
        layers
    }

    /// The state-independent log σ [1, A] (the one parameter outside the linear layers).
    pub fn log_std(&self) -> &Tensor {
        &self.log_std
    }

    /// [`ActorCritic::forward`] that also returns, for every linear layer in
    /// [`ActorCritic::linear_layers`]' order, its input and its pre-activation output: what
    /// K-FAC's factors are made of (ACKTR). The outputs equal `forward`'s.
    pub fn forward_traced(&self, obs: &Tensor) -> (Tensor, Tensor, Tensor, Vec<LayerTrace>) {
        let mut traces = Vec::with_capacity(self.actor.len() + self.critic.len() + 2);
        let mut traced = |layer: &nn::Linear, input: &Tensor| {
            let output = layer.forward(input);
            traces.push(LayerTrace { input: input.shallow_clone(), output: output.shallow_clone() });
            output
        };
        let activate = |h: Tensor| match self.spec.activation {
            Activation::Tanh => h.tanh(),
            Activation::Relu => h.relu(),
        };
        let mut a = obs.shallow_clone();
        for l in &self.actor {
            a = activate(traced(l, &a));
        }
        let mean = traced(&self.mean_head, &a);
        let trunk = if self.spec.shared_trunk {
            a
        } else {
            let mut c = obs.shallow_clone();
            for l in &self.critic {
                c = activate(traced(l, &c));
            }
            c
        };
        let value = traced(&self.value_head, &trunk).squeeze_dim(-1);
        let log_std = self.log_std.expand_as(&mean);
        (mean, log_std, value, traces)
    }
}

/// One linear layer's activity in a forward pass: y = x Wᵀ + b.
pub struct LayerTrace {
    /// x [B, in].
    pub input: Tensor,
    /// y [B, out] (before the activation), part of the autograd graph.
    pub output: Tensor,
}

/// log N(a; μ, σ²) summed over the action dimensions: [B].
pub fn gaussian_log_prob(action: &Tensor, mean: &Tensor, log_std: &Tensor) -> Tensor {
    let var = (log_std * 2.0).exp();
    let ln2pi = (2.0 * std::f64::consts::PI).ln();
    ((action - mean).pow_tensor_scalar(2) / (var * 2.0) * -1.0 - log_std - 0.5 * ln2pi).sum_dim_intlist(
        -1,
        false,
        Kind::Float,
    )
}

/// Entropy of the diagonal Gaussian summed over the action dimensions: [B].
pub fn gaussian_entropy(log_std: &Tensor) -> Tensor {
    let c = 0.5 + 0.5 * (2.0 * std::f64::consts::PI).ln();
    (log_std + c).sum_dim_intlist(-1, false, Kind::Float)
}

/// A [rows, cols] float tensor from a slice.
pub fn tensor2(data: &[f32], rows: usize, cols: usize) -> Tensor {
    Tensor::from_slice(data).view([rows as i64, cols as i64])
}

/// Copies a float tensor's values (row-major) into `dst`, which must hold exactly as many.
///
/// # Panics
/// When the sizes differ or the tensor is not of kind float.
pub fn copy_into(t: &Tensor, dst: &mut [f32]) {
    let t = t.contiguous();
    assert_eq!(t.numel(), dst.len(), "tensor of shape {:?} copied into {} floats", t.size(), dst.len());
    t.copy_data(dst, dst.len());
}

/// A libtorch error as the crate's error.
pub fn torch_err(e: tch::TchError) -> crate::Error {
    crate::Error::Internal(format!("libtorch: {e}"))
}
