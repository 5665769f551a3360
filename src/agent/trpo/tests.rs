//! TRPO's tests: conjugate gradient on an explicit SPD system, the Fisher-vector product against
//! the explicit Jacobian outer product, the line search's bound and restore, the critic's fit.

use super::*;
use crate::agent::config::Algo;
use crate::agent::net::NetSpec;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

fn vector(t: &Tensor) -> Vec<f64> {
    Vec::<f64>::try_from(t.to_kind(Kind::Double).flatten(0, -1)).unwrap()
}

fn normals(n: usize, seed: u64) -> Vec<f32> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| StandardNormal.sample(&mut rng)).collect()
}

/// A small Gaussian policy: `obs_dim` inputs, two actions, one tanh layer of `hidden`.
fn small_net(obs_dim: usize, hidden: usize) -> ActorCritic {
    let mut cfg = TrainConfig { actor_hidden: vec![hidden], ..TrainConfig::default() };
    cfg.learner.actor_critic_mut().unwrap().critic_hidden = vec![hidden];
    ActorCritic::new(NetSpec::new(&cfg, obs_dim, 2))
}

fn set_log_std(net: &ActorCritic, values: &[f32]) {
    let log_std = &net.vs.variables()["log_std"];
    tch::no_grad(|| log_std.shallow_clone().copy_(&Tensor::from_slice(values).view([1, -1])));
}

fn bits(params: &[Tensor]) -> Vec<u32> {
    params.iter().flat_map(|p| Vec::<f32>::try_from(p.flatten(0, -1)).unwrap()).map(f32::to_bits).collect()
}

#[test]
fn conjugate_gradient_solves_a_small_explicit_spd_system() {
    // A = MᵀM + I, 5 × 5, M with entries from a fixed formula.
    let m: Vec<f64> = (0..25).map(|k| ((k * 7 % 11) as f64 - 5.0) / 3.0).collect();
    let mut a = [[0.0f64; 5]; 5];
    for (i, row) in a.iter_mut().enumerate() {
        for (j, aij) in row.iter_mut().enumerate() {
            *aij = (0..5).map(|k| m[k * 5 + i] * m[k * 5 + j]).sum::<f64>() + if i == j { 1.0 } else { 0.0 };
        }
    }
    let a_t = Tensor::from_slice(&a.concat()).view([5, 5]);
    let b = [1.0f64, -2.0, 0.5, 3.0, -1.0];
    let product = |v: &Tensor| Ok(a_t.mv(v));
    let (x, iters) = conjugate_gradient(product, &Tensor::from_slice(&b), 50, 1e-20).unwrap();
    let x = vector(&x);
    let residual: f64 =
        (0..5).map(|i| ((0..5).map(|j| a[i][j] * x[j]).sum::<f64>() - b[i]).powi(2)).sum::<f64>().sqrt();
    let b_norm = b.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(residual / b_norm < 1e-6, "relative residual {}", residual / b_norm);
    assert!(iters <= 6, "conjugate gradient ends in about n = 5 iterations, took {iters}");
    // The cap is respected, and two iterations are not enough here.
    let (x2, iters2) = conjugate_gradient(product, &Tensor::from_slice(&b), 2, 1e-20).unwrap();
    let x2 = vector(&x2);
    let r2: f64 = (0..5).map(|i| ((0..5).map(|j| a[i][j] * x2[j]).sum::<f64>() - b[i]).powi(2)).sum::<f64>();
    assert_eq!(iters2, 2);
    assert!(r2.sqrt() / b_norm > 1e-3);
    // A zero right-hand side needs no iteration.
    let (x0, iters0) =
        conjugate_gradient(product, &Tensor::zeros([5], (Kind::Double, tch::Device::Cpu)), 9, 1e-10).unwrap();
    assert_eq!((iters0, vector(&x0)), (0, vec![0.0; 5]));
}

/// For a Gaussian policy with a state-independent log σ, the Hessian of the mean
/// KL(π_old ‖ π_θ) at θ_old is (1/B) Σ_b J_bᵀ diag(σ⁻²) J_b over the mean's parameters
/// (J_b = ∂μ(s_b)/∂θ) and 2·I over log σ, with no cross terms.
#[test]
fn the_fisher_vector_product_equals_the_explicit_jacobian_outer_product() {
    let net = small_net(3, 4);
    let sigma = [-0.3f32, 0.4];
    set_log_std(&net, &sigma);
    let b = 5;
    let obs = Tensor::from_slice(&normals(b * 3, 1)).view([b as i64, 3]);
    let params = policy_parameters(&net);
    let names: Vec<String> = {
        let mut n: Vec<String> = net.vs.variables().into_keys().filter(|k| !k.starts_with("critic")).collect();
        n.retain(|k| !k.starts_with("value"));
        n.sort();
        n
    };
    let sizes: Vec<usize> = params.iter().map(|p| p.numel()).collect();
    let n: usize = sizes.iter().sum();
    let (mean, log_std, _) = net.forward(&obs);
    // Jacobian rows of every mean component over the non-log σ parameters, placed at their offsets.
    let mut f = vec![vec![0.0f64; n]; n];
    let mean_params: Vec<(usize, &Tensor)> = {
        let mut offset = 0;
        let mut v = Vec::new();
        for ((name, p), s) in names.iter().zip(&params).zip(&sizes) {
            if name != "log_std" {
                v.push((offset, p));
            } else {
                for k in 0..*s {
                    f[offset + k][offset + k] = 2.0;
                }
            }
            offset += s;
        }
        v
    };
    for row in 0..b as i64 {
        for j in 0..2 {
            let inputs: Vec<&Tensor> = mean_params.iter().map(|(_, p)| *p).collect();
            let grads = Tensor::run_backward(&[mean.get(row).get(j)], &inputs, true, false);
            let mut jac = vec![0.0f64; n];
            for ((offset, _), g) in mean_params.iter().zip(&grads) {
                for (k, v) in vector(g).into_iter().enumerate() {
                    jac[offset + k] = v;
                }
            }
            let w = (-2.0 * f64::from(sigma[j as usize])).exp() / b as f64;
            for p in 0..n {
                for q in 0..n {
                    f[p][q] += w * jac[p] * jac[q];
                }
            }
        }
    }
    let damping = 0.1;
    let fisher = FisherProduct::new(&mean, &log_std, &params, damping).unwrap();
    for seed in [2, 3] {
        let v = normals(n, seed);
        let got = vector(&fisher.apply(&Tensor::from_slice(&v)).unwrap());
        let want: Vec<f64> = (0..n)
            .map(|p| (0..n).map(|q| f[p][q] * f64::from(v[q])).sum::<f64>() + damping * f64::from(v[p]))
            .collect();
        let err = got.iter().zip(&want).map(|(g, w)| (g - w).powi(2)).sum::<f64>().sqrt();
        let norm = want.iter().map(|w| w * w).sum::<f64>().sqrt();
        assert!(err / norm < 1e-4, "relative error {} (|Fv| {norm})", err / norm);
    }
}

/// 64 states, actions drawn from the policy, advantages favouring a larger first action.
struct Fixed {
    obs: Tensor,
    actions: Tensor,
    old_log_prob: Tensor,
    advantages: Tensor,
    returns: Tensor,
}

fn fixed_batch(net: &ActorCritic) -> Fixed {
    let b = 64i64;
    let obs = Tensor::from_slice(&normals(64 * 3, 4)).view([b, 3]);
    let (mean, log_std, _) = tch::no_grad(|| net.forward(&obs));
    let actions = &mean + log_std.exp() * Tensor::from_slice(&normals(64 * 2, 5)).view([b, 2]);
    let old_log_prob = gaussian_log_prob(&actions, &mean, &log_std);
    let advantages = actions.select(1, 0) + Tensor::from_slice(&normals(64, 6)) * 0.1;
    let returns = Tensor::from_slice(&normals(64, 7));
    Fixed { obs, actions, old_log_prob, advantages, returns }
}

impl Fixed {
    fn batch(&self) -> TrpoBatch<'_> {
        TrpoBatch {
            obs: &self.obs,
            actions: &self.actions,
            old_log_prob: &self.old_log_prob,
            advantages: &self.advantages,
            returns: &self.returns,
        }
    }
}

fn region(max_kl: f64) -> TrustRegion {
    TrustRegion { max_kl, cg_max_steps: 15, cg_damping: 0.1, shrink: 0.8, max_trials: 10, norm_adv: true }
}

/// Mean KL and surrogate of `net` against the (mean, log σ) recorded before, in f64 from
/// the closed forms.
fn kl_and_surrogate(net: &ActorCritic, data: &Fixed, old_mean: &[f64], old_log_std: &[f64]) -> (f64, f64) {
    let (mean, log_std, _) = tch::no_grad(|| net.forward(&data.obs));
    let (mean, log_std) = (vector(&mean), vector(&log_std));
    let actions = vector(&data.actions);
    let adv = vector(&data.advantages);
    let adv_mean = adv.iter().sum::<f64>() / 64.0;
    let adv_std = (adv.iter().map(|a| (a - adv_mean).powi(2)).sum::<f64>() / 63.0).sqrt();
    let (mut kl, mut surrogate) = (0.0, 0.0);
    for (row, a) in adv.iter().enumerate() {
        let mut log_ratio = 0.0;
        for j in 0..2 {
            let k = row * 2 + j;
            let (s0, s1) = (old_log_std[k].exp(), log_std[k].exp());
            kl += (log_std[k] - old_log_std[k]) + (s0 * s0 + (old_mean[k] - mean[k]).powi(2)) / (2.0 * s1 * s1) - 0.5;
            let z = |m: f64, s: f64| -((actions[k] - m) / s).powi(2) / 2.0 - s.ln();
            log_ratio += z(mean[k], s1) - z(old_mean[k], s0);
        }
        surrogate += log_ratio.exp() * (a - adv_mean) / (adv_std + 1e-8);
    }
    (kl / 64.0, surrogate / 64.0)
}

#[test]
fn an_accepted_step_keeps_the_kl_bound_and_improves_the_surrogate() {
    for max_kl in [1e-2, 1e-4, 1e-6] {
        let net = small_net(3, 8);
        set_log_std(&net, &[-0.5, 0.0]);
        let data = fixed_batch(&net);
        let (old_mean, old_log_std, _) = tch::no_grad(|| net.forward(&data.obs));
        let (old_mean, old_log_std) = (vector(&old_mean), vector(&old_log_std));
        let (_, before) = kl_and_surrogate(&net, &data, &old_mean, &old_log_std);
        let params = policy_parameters(&net);
        let start = bits(&params);
        let step = policy_step(&net, &params, &data.batch(), &region(max_kl)).unwrap();
        let (kl, after) = kl_and_surrogate(&net, &data, &old_mean, &old_log_std);
        assert!(kl <= max_kl, "δ {max_kl}: KL {kl}");
        if step.accepted {
            assert!(after > before, "δ {max_kl}: surrogate {before} → {after}");
            assert!((step.kl - kl).abs() <= 1e-4 * max_kl, "reported KL {} vs {kl}", step.kl);
            assert!((step.surrogate_after - after).abs() < 1e-4 && (step.surrogate_before - before).abs() < 1e-4);
            assert!(step.failed_trials < 10 && step.cg_iterations >= 1);
        } else {
            assert_eq!(bits(&params), start, "a rejected step leaves the policy as it was");
        }
        if max_kl == 1e-2 {
            assert!(step.accepted, "a step within 0.01 improves this surrogate");
            assert!(kl > 0.01 * 0.8f64.powi(10), "the step is not vanishingly small: KL {kl}");
            let (new_mean, _, _) = tch::no_grad(|| net.forward(&data.obs));
            let moved = vector(&new_mean).iter().zip(&old_mean).step_by(2).map(|(n, o)| n - o).sum::<f64>();
            assert!(moved > 0.0, "the first action's mean moves up, where the advantage is: {moved}");
        }
    }
}

#[test]
fn a_rejected_line_search_restores_the_parameters_bit_for_bit() {
    let net = small_net(3, 8);
    let data = fixed_batch(&net);
    let batch = data.batch();
    let params = policy_parameters(&net);
    let start = bits(&params);
    // Advantages all zero: no gradient, the step is rejected before the line search.
    let zero = data.advantages.zeros_like();
    let flat_batch = TrpoBatch { advantages: &zero, ..data.batch() };
    let step = policy_step(&net, &params, &flat_batch, &region(0.01)).unwrap();
    assert!(!step.accepted && step.kl == 0.0 && step.surrogate_after == step.surrogate_before);
    assert_eq!(bits(&params), start);
    // Searching along −g, where the surrogate only falls: every trial fails.
    let (mean, log_std, _) = net.forward(&data.obs);
    let adv = (&data.advantages - data.advantages.mean(Kind::Float)) / (data.advantages.std(true) + 1e-8);
    let objective = Objective {
        batch: &batch,
        advantages: adv,
        old_mean: mean.detach().copy(),
        old_log_std: log_std.detach().copy(),
    };
    let surrogate = objective.surrogate(&mean, &log_std);
    let g = flat(&Tensor::run_backward(&[&surrogate], &params, false, false));
    let before = surrogate.double_value(&[]);
    let found = line_search(&net, &params, &objective, &(-g * 0.1), &region(10.0), before);
    assert_eq!(found, None);
    assert_eq!(bits(&params), start, "the trials moved the parameters; the restore is exact");
}

#[test]
fn the_critic_fit_lowers_the_value_loss_and_leaves_the_policy_alone() {
    let mut cfg = TrainConfig { n_steps: 16, num_envs: 4, ..TrainConfig::for_algo(Algo::Trpo) };
    let AlgoConfig::Trpo(trpo) = &mut cfg.learner else { unreachable!() };
    trpo.num_minibatches = 4;
    let net = ActorCritic::new(NetSpec::new(&cfg, 3, 2));
    let mut trpo = Trpo::new(&cfg, &net).unwrap();
    let data = fixed_batch(&net);
    let mse = || {
        tch::no_grad(|| (net.value(&data.obs) - &data.returns).pow_tensor_scalar(2).mean(Kind::Float)).double_value(&[])
    };
    let before = mse();
    let policy = policy_parameters(&net);
    let start = bits(&policy);
    let loss = trpo.fit_critic(&net, &data.batch()).unwrap();
    assert!(mse() < before, "value loss {before} → {}", mse());
    assert!(loss.is_finite() && loss > 0.0);
    assert_eq!(bits(&policy), start, "the critic's Adam holds no policy parameter");
}

#[test]
fn a_shared_trunk_is_refused_naming_the_field() {
    let err = TrainConfig::from_toml(Algo::Trpo, "shared_trunk = true").unwrap_err().to_string();
    assert!(err.contains("`shared_trunk` is not a field of trpo"), "{err}");
    let cfg = TrainConfig::for_algo(Algo::Trpo);
    let net = ActorCritic::new(NetSpec { shared_trunk: true, ..NetSpec::new(&cfg, 3, 2) });
    let err = Trpo::new(&cfg, &net).err().unwrap();
    assert!(matches!(&err, Error::InvalidConfig { message, .. } if message.contains("shared_trunk")), "{err}");
}
