//! Kronecker-factored approximate curvature (K-FAC, Martens & Grosse 2015) as ACKTR uses it
//! (Wu et al. 2017), with the update rule of Stable-Baselines' `KfacOptimizer`
//! (stable_baselines/acktr/kfac.py) at the settings its ACKTR passes: momentum 0.9, damping
//! ε = 0.01, statistics decay 0.99, eigendecompositions every `kfac_update` = 1 updates, 10 cold
//! updates, no weight decay, synchronous.
//!
//! For a linear layer y = x Wᵀ + b the Fisher block of (W, b) is approximated by a Kronecker
//! product of two small covariances:
//! - the input factor A = E[x̃ x̃ᵀ], x̃ = [x, 1] (the bias as a homogeneous coordinate), and
//! - the output-gradient factor G = E[δ δᵀ], δ = ∂ℓᵢ/∂yᵢ the gradient of one sample's sampled
//!   loss (the Fisher loss, e.g. −log π(a|s) with a drawn from π) with respect to its
//!   pre-activation. The batch loss is a mean, so δ is the per-row gradient of the batch loss
//!   times the batch size (SB2: "assume sampled loss is averaged").
//!
//! Per update ([`Kfac::update_stats`], then [`Kfac::step`]):
//! 1. statistics: for the first `cold_iter` updates A and G are the plain mean of the batches'
//!    factors (starting from zero), afterwards running averages A ← d·A + (1 − d)·A_batch;
//!    from update `cold_iter` on, every `update_every` updates, A = Q_A diag(e_A) Q_Aᵀ and
//!    G = Q_G diag(e_G) Q_Gᵀ are recomputed (eigenvalues below 10⁻⁶ set to 0, as SB2's
//!    `detect_min_val`);
//! 2. the step. During the first `cold_iter` updates: SGD with momentum m at the learning rate
//!    on the gradient clipped to `max_grad_norm` (SB2's cold start). Afterwards: the natural
//!    gradient of each layer, U = Q_G [(Q_Gᵀ ∇ Q_A) ⊘ (e_G e_Aᵀ + ε)] Q_Aᵀ on ∇ = [∇W | ∇b]
//!    (which is (G ⊗ A + εI)⁻¹ ∇), the gradient unchanged for parameters outside linear layers
//!    (log σ); the quadratic KL estimate of a step of the learning rate η, vFv = η² Σ Uᵀ∇, sets
//!    the scale s = min(1, √(clip / vFv)), so the step η·s·U has s²·vFv ≤ clip; then SGD with
//!    momentum m at the rate η·(1 − m) on s·U.
//!
//! Simplification against SB2: SB2 runs its warm-up through a TensorFlow `cond` whose
//! natural-gradient branch also executes on the last cold update; here an update is either cold
//! or natural. The cold and natural steps keep separate momentum buffers, as SB2's two
//! `MomentumOptimizer`s do.

use tch::{Kind, Tensor};

use super::net::torch_err;
use crate::Result;

/// K-FAC's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KfacParams {
    /// Trust region: the largest quadratic KL estimate of a step. SB2's `kfac_clip`, 0.001.
    pub kl_clip: f64,
    /// Damping ε added to the products of the factors' eigenvalues. 0.01.
    pub damping: f64,
    /// Momentum m of both SGD steps. 0.9.
    pub momentum: f64,
    /// Decay d of the factors' running averages. 0.99.
    pub stats_decay: f64,
    /// Recompute the eigendecompositions every this many statistics updates. 1.
    pub update_every: usize,
    /// Updates of plain momentum SGD (and of averaged statistics) at the start. 10.
    pub cold_iter: usize,
    /// Global gradient-norm clip of the cold steps. 0.5.
    pub max_grad_norm: f64,
}

/// What one [`Kfac::step`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KfacStep {
    /// It was a cold (plain momentum SGD) step.
    pub cold: bool,
    /// Quadratic KL estimate vFv of the unscaled step (NaN for a cold step).
    pub vfv: f64,
    /// Scale s applied to the natural gradient (1 when inside the trust region; NaN for a cold
    /// step).
    pub scale: f64,
}

/// One Kronecker-factored linear layer.
struct FactoredLayer {
    /// W [out, in] (shares storage with the network's variable).
    weight: Tensor,
    /// b [out].
    bias: Tensor,
    /// Running A [in + 1, in + 1].
    a: Tensor,
    /// Running G [out, out].
    g: Tensor,
    /// Eigendecomposition of A (eigenvalues, eigenvectors as columns).
    eig_a: (Tensor, Tensor),
    /// Eigendecomposition of G.
    eig_g: (Tensor, Tensor),
}

/// The K-FAC optimiser over some linear layers and some other (unfactored) parameters.
pub struct Kfac {
    params: KfacParams,
    layers: Vec<FactoredLayer>,
    /// Parameters outside linear layers (updated with their plain gradient).
    others: Vec<Tensor>,
    /// Momentum buffers of the natural steps, in [`Kfac::parameters`]' order.
    momentum: Vec<Tensor>,
    /// Momentum buffers of the cold steps.
    cold_momentum: Vec<Tensor>,
    /// Statistics updates done.
    stats_steps: usize,
    /// Steps done.
    steps: usize,
    /// The eigendecompositions have been computed at least once.
    eigen_ready: bool,
}

/// The batch's input factor x̃ᵀx̃ / B with x̃ = [x, 1] ([B, in] → [in + 1, in + 1]).
pub fn input_factor(x: &Tensor) -> Tensor {
    let x = x.detach();
    let b = x.size()[0];
    let ones = Tensor::ones([b, 1], (Kind::Float, x.device()));
    let xt = Tensor::cat(&[x, ones], 1);
    xt.transpose(0, 1).matmul(&xt) / b as f64
}

/// The batch's output-gradient factor from `dy`, the gradient of the batch-mean sampled loss
/// with respect to the layer's pre-activations [B, out]: per-sample gradients δ = B·dy, then
/// δᵀδ / B.
pub fn output_grad_factor(dy: &Tensor) -> Tensor {
    let b = dy.size()[0];
    let delta = dy.detach() * b as f64;
    delta.transpose(0, 1).matmul(&delta) / b as f64
}

/// Eigendecomposition of a symmetric factor, eigenvalues ≤ 10⁻⁶ set to 0.
fn eigen(factor: &Tensor) -> (Tensor, Tensor) {
    let (values, vectors) = factor.linalg_eigh("L");
    let kept = values.gt(1e-6).to_kind(Kind::Float);
    (values * kept, vectors)
}

impl Kfac {
    /// K-FAC over `layers` (weight [out, in], bias [out] pairs of the network's variables) and
    /// `others`, with zero statistics and identity eigendecompositions.
    pub fn new(params: KfacParams, layers: &[(Tensor, Tensor)], others: &[Tensor]) -> Kfac {
        let layers: Vec<FactoredLayer> = layers
            .iter()
            .map(|(w, b)| {
                let (out, inp) = (w.size()[0], w.size()[1]);
                let opts = (Kind::Float, w.device());
                FactoredLayer {
                    weight: w.shallow_clone(),
                    bias: b.shallow_clone(),
                    a: Tensor::zeros([inp + 1, inp + 1], opts),
                    g: Tensor::zeros([out, out], opts),
                    eig_a: (Tensor::ones([inp + 1], opts), Tensor::eye(inp + 1, opts)),
                    eig_g: (Tensor::ones([out], opts), Tensor::eye(out, opts)),
                }
            })
            .collect();
        let mut k = Kfac {
            params,
            layers,
            others: others.iter().map(Tensor::shallow_clone).collect(),
            momentum: Vec::new(),
            cold_momentum: Vec::new(),
            stats_steps: 0,
            steps: 0,
            eigen_ready: false,
        };
        k.momentum = k.parameters().iter().map(Tensor::zeros_like).collect();
        k.cold_momentum = k.parameters().iter().map(Tensor::zeros_like).collect();
        k
    }

    /// Every parameter, in the order [`Kfac::step`] takes gradients: W₀, b₀, W₁, b₁, …, then the
    /// others.
    pub fn parameters(&self) -> Vec<Tensor> {
        let mut p = Vec::with_capacity(2 * self.layers.len() + self.others.len());
        for l in &self.layers {
            p.push(l.weight.shallow_clone());
            p.push(l.bias.shallow_clone());
        }
        p.extend(self.others.iter().map(Tensor::shallow_clone));
        p
    }

    /// The running factors (A, G) of layer `i`.
    pub fn factors(&self, i: usize) -> (&Tensor, &Tensor) {
        (&self.layers[i].a, &self.layers[i].g)
    }

    /// Folds one batch into the statistics: for each layer, its input x [B, in] and the
    /// gradient of the batch-mean sampled loss with respect to its pre-activations [B, out];
    /// recomputes the eigendecompositions when due (see the module docs).
    ///
    /// # Panics
    /// When the count of pairs differs from the count of layers.
    pub fn update_stats(&mut self, batch: &[(Tensor, Tensor)]) {
        assert_eq!(batch.len(), self.layers.len(), "one (input, output gradient) pair per layer");
        let p = self.params;
        tch::no_grad(|| {
            for (layer, (x, dy)) in self.layers.iter_mut().zip(batch) {
                let (fa, fg) = (input_factor(x), output_grad_factor(dy));
                if self.stats_steps < p.cold_iter {
                    let w = 1.0 / p.cold_iter as f64;
                    layer.a = &layer.a + fa * w;
                    layer.g = &layer.g + fg * w;
                } else {
                    layer.a = &layer.a * p.stats_decay + fa * (1.0 - p.stats_decay);
                    layer.g = &layer.g * p.stats_decay + fg * (1.0 - p.stats_decay);
                }
            }
        });
        self.stats_steps += 1;
        if self.stats_steps >= p.cold_iter && self.stats_steps.is_multiple_of(p.update_every) {
            tch::no_grad(|| {
                for layer in &mut self.layers {
                    layer.eig_a = eigen(&layer.a);
                    layer.eig_g = eigen(&layer.g);
                }
            });
            self.eigen_ready = true;
        }
    }

    /// The natural-gradient direction for `grads` (in [`Kfac::parameters`]' order): each
    /// layer's (G ⊗ A + εI)⁻¹ [∇W | ∇b] from the current eigendecompositions, the other
    /// gradients unchanged. Before the first eigendecomposition: the gradients themselves.
    pub fn precondition(&self, grads: &[Tensor]) -> Vec<Tensor> {
        if !self.eigen_ready {
            return grads.iter().map(Tensor::shallow_clone).collect();
        }
        tch::no_grad(|| {
            let mut out = Vec::with_capacity(grads.len());
            for (i, layer) in self.layers.iter().enumerate() {
                let (gw, gb) = (&grads[2 * i], &grads[2 * i + 1]);
                let inp = gw.size()[1];
                let joined = Tensor::cat(&[gw.shallow_clone(), gb.unsqueeze(1)], 1);
                let ((ea, qa), (eg, qg)) = (&layer.eig_a, &layer.eig_g);
                let projected = qg.transpose(0, 1).matmul(&joined).matmul(qa);
                let denominator = eg.unsqueeze(1) * ea.unsqueeze(0) + self.params.damping;
                let natural = qg.matmul(&(projected / denominator)).matmul(&qa.transpose(0, 1));
                out.push(natural.narrow(1, 0, inp).contiguous());
                out.push(natural.select(1, inp).contiguous());
            }
            out.extend(grads[2 * self.layers.len()..].iter().map(Tensor::shallow_clone));
            out
        })
    }

    /// One step from the gradients of the training loss, in [`Kfac::parameters`]' order, at
    /// learning rate `lr` (see the module docs). Moves the network's variables in place.
    ///
    /// # Errors
    /// A gradient list of the wrong length or a non-finite step.
    pub fn step(&mut self, grads: &[Tensor], lr: f64) -> Result<KfacStep> {
        let params = self.parameters();
        if grads.len() != params.len() {
            return Err(crate::Error::Internal(format!(
                "K-FAC step: {} gradients for {} parameters",
                grads.len(),
                params.len()
            )));
        }
        let p = self.params;
        self.steps += 1;
        if self.steps <= p.cold_iter {
            let norm = tch::no_grad(|| {
                grads.iter().map(|g| g.pow_tensor_scalar(2).sum(Kind::Float).double_value(&[])).sum::<f64>().sqrt()
            });
            let clip = if norm > p.max_grad_norm { p.max_grad_norm / (norm + 1e-6) } else { 1.0 };
            tch::no_grad(|| {
                for ((param, buf), g) in params.iter().zip(&mut self.cold_momentum).zip(grads) {
                    *buf = &*buf * p.momentum + g * clip;
                    let _ = param.shallow_clone().g_sub_(&(&*buf * lr));
                }
            });
            return Ok(KfacStep { cold: true, vfv: f64::NAN, scale: f64::NAN });
        }
        let natural = self.precondition(grads);
        let vfv = tch::no_grad(|| {
            natural.iter().zip(grads).map(|(u, g)| (u * g).sum(Kind::Float).double_value(&[])).sum::<f64>() * lr * lr
        });
        if !vfv.is_finite() {
            return Err(crate::Error::Internal(format!("K-FAC step: non-finite KL estimate {vfv}")));
        }
        let scale = if vfv > p.kl_clip { (p.kl_clip / vfv).sqrt() } else { 1.0 };
        tch::no_grad(|| {
            for ((param, buf), u) in params.iter().zip(&mut self.momentum).zip(&natural) {
                *buf = &*buf * p.momentum + u * scale;
                let _ = param.shallow_clone().g_sub_(&(&*buf * (lr * (1.0 - p.momentum))));
            }
        });
        Ok(KfacStep { cold: false, vfv, scale })
    }
}

/// Gradients of `loss` with respect to `inputs` (tensors of the graph, not only leaves).
///
/// # Errors
/// libtorch errors (e.g. an input the loss does not depend on).
pub fn gradients(loss: &Tensor, inputs: &[Tensor], keep_graph: bool) -> Result<Vec<Tensor>> {
    Tensor::f_run_backward(&[loss], inputs, keep_graph, false).map_err(torch_err)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> KfacParams {
        KfacParams {
            kl_clip: 0.001,
            damping: 0.01,
            momentum: 0.9,
            stats_decay: 0.99,
            update_every: 1,
            cold_iter: 0,
            max_grad_norm: 0.5,
        }
    }

    fn close(a: &Tensor, b: &Tensor, tol: f64) -> bool {
        let diff = (a - b).abs().max().double_value(&[]);
        let scale = b.abs().max().double_value(&[]).max(1.0);
        diff <= tol * scale
    }

    /// Explicit dense (G ⊗ A + εI) acting on vec([∇W | ∇b]) (row-major vec of [out, in + 1]).
    fn dense_fisher(a: &Tensor, g: &Tensor, eps: f64) -> Tensor {
        let n = g.size()[0] * a.size()[0];
        g.kron(a) + Tensor::eye(n, (Kind::Float, tch::Device::Cpu)) * eps
    }

    #[test]
    fn factors_are_the_explicit_expectations_over_the_batch() {
        tch::manual_seed(0);
        let x = Tensor::randn([6, 3], (Kind::Float, tch::Device::Cpu));
        let a = input_factor(&x);
        // By hand: the mean of x̃ᵢ x̃ᵢᵀ over rows, x̃ = [x, 1].
        let mut explicit = Tensor::zeros([4, 4], (Kind::Float, tch::Device::Cpu));
        for i in 0..6 {
            let xi = Tensor::cat(&[x.get(i), Tensor::ones([1], (Kind::Float, tch::Device::Cpu))], 0);
            explicit += xi.unsqueeze(1).matmul(&xi.unsqueeze(0)) / 6.0;
        }
        assert!(close(&a, &explicit, 1e-6));
        assert!((a.double_value(&[3, 3]) - 1.0).abs() < 1e-6, "the homogeneous coordinate's second moment is 1");
        // G from the batch-mean loss's gradient equals the mean of per-sample gradients' outer
        // products, each per-sample gradient taken by autograd on that sample's own loss.
        let w = Tensor::randn([2, 3], (Kind::Float, tch::Device::Cpu)).set_requires_grad(true);
        let y = x.matmul(&w.transpose(0, 1));
        let per_sample =
            |y: &Tensor| (y.tanh() * Tensor::from_slice(&[1.0f32, -2.0])).sum_dim_intlist(-1, false, Kind::Float);
        let loss = per_sample(&y).mean(Kind::Float);
        let dy = gradients(&loss, &[y.shallow_clone()], false).unwrap().remove(0);
        let g = output_grad_factor(&dy);
        let mut explicit = Tensor::zeros([2, 2], (Kind::Float, tch::Device::Cpu));
        for i in 0..6 {
            let yi = x.get(i).unsqueeze(0).matmul(&w.transpose(0, 1));
            let li = per_sample(&yi).sum(Kind::Float);
            let d = gradients(&li, &[yi.shallow_clone()], false).unwrap().remove(0).squeeze();
            explicit += d.unsqueeze(1).matmul(&d.unsqueeze(0)) / 6.0;
        }
        assert!(close(&g, &explicit, 1e-5), "{g:?} vs {explicit:?}");
    }

    #[test]
    fn statistics_average_during_the_cold_start_then_decay() {
        let w = Tensor::zeros([1, 1], (Kind::Float, tch::Device::Cpu));
        let b = Tensor::zeros([1], (Kind::Float, tch::Device::Cpu));
        let mut k = Kfac::new(KfacParams { cold_iter: 2, stats_decay: 0.5, ..params() }, &[(w, b)], &[]);
        let batch = |v: f32| (Tensor::from_slice(&[v]).view([1, 1]), Tensor::from_slice(&[v]).view([1, 1]));
        k.update_stats(&[batch(1.0)]);
        k.update_stats(&[batch(3.0)]);
        // A[0, 0]: mean of 1² and 3² = 5; then 0.5·5 + 0.5·2² = 4.5.
        assert!((k.factors(0).0.double_value(&[0, 0]) - 5.0).abs() < 1e-6);
        k.update_stats(&[batch(2.0)]);
        assert!((k.factors(0).0.double_value(&[0, 0]) - 4.5).abs() < 1e-6);
        // G[0, 0] of one-row batches: δ = dy, the same numbers.
        assert!((k.factors(0).1.double_value(&[0, 0]) - 4.5).abs() < 1e-6);
    }

    #[test]
    fn the_natural_gradient_is_the_damped_kronecker_inverse_and_the_step_stays_in_the_trust_region() {
        tch::manual_seed(1);
        let opts = (Kind::Float, tch::Device::Cpu);
        let w = Tensor::randn([3, 2], opts);
        let b = Tensor::randn([3], opts);
        let log_std = Tensor::zeros([1, 2], opts);
        for (lr, clip) in [(0.25, 0.001), (1e-4, 0.001), (0.5, 1e-6)] {
            let p = KfacParams { kl_clip: clip, ..params() };
            let mut k = Kfac::new(p, &[(w.copy(), b.copy())], &[log_std.copy()]);
            let x = Tensor::randn([16, 2], opts);
            let dy = Tensor::randn([16, 3], opts) / 16.0;
            k.update_stats(&[(x, dy)]);
            let grads = vec![Tensor::randn([3, 2], opts), Tensor::randn([3], opts), Tensor::randn([1, 2], opts)];
            let natural = k.precondition(&grads);
            // Against a dense solve of (G ⊗ A + εI) u = vec([∇W | ∇b]).
            let (a, g) = (k.factors(0).0.copy(), k.factors(0).1.copy());
            let (a, g) = (&a, &g);
            let joined = Tensor::cat(&[grads[0].shallow_clone(), grads[1].unsqueeze(1)], 1).reshape([-1]);
            let dense = dense_fisher(a, g, p.damping).to_kind(Kind::Double);
            let u = Tensor::linalg_solve(&dense, &joined.to_kind(Kind::Double), true).to_kind(Kind::Float).view([3, 3]);
            assert!(close(&natural[0], &u.narrow(1, 0, 2), 1e-3), "weights");
            assert!(close(&natural[1], &u.select(1, 2), 1e-3), "bias");
            assert!(close(&natural[2], &grads[2], 0.0), "log σ passes unchanged");
            // The step's quadratic KL estimate under the same damped Fisher never exceeds the clip.
            let before: Vec<Tensor> = k.parameters().iter().map(Tensor::copy).collect();
            let s = k.step(&grads, lr).unwrap();
            assert!(!s.cold);
            let step: Vec<Tensor> = before.iter().zip(k.parameters()).map(|(b, a)| b - a).collect();
            // Momentum starts at zero: the first step is lr·(1 − m)·s·U; the estimate is taken of
            // the η·s·U step as SB2 does.
            let scaled: Vec<Tensor> = step.iter().map(|d| d / (1.0 - p.momentum)).collect();
            let sw = Tensor::cat(&[scaled[0].shallow_clone(), scaled[1].unsqueeze(1)], 1).reshape([-1]);
            let quad = sw.dot(&dense_fisher(a, g, p.damping).mv(&sw)).double_value(&[])
                + scaled[2].pow_tensor_scalar(2).sum(Kind::Float).double_value(&[]);
            assert!(quad <= clip * (1.0 + 1e-3), "lr {lr}: quadratic KL {quad} > clip {clip}");
            if s.scale < 1.0 {
                assert!((quad - clip).abs() <= clip * 1e-3, "a clipped step sits on the trust region's edge");
            } else {
                assert!((quad - s.vfv).abs() <= s.vfv * 1e-3 + 1e-12);
            }
        }
    }

    #[test]
    fn cold_steps_are_clipped_momentum_sgd() {
        let opts = (Kind::Float, tch::Device::Cpu);
        let w = Tensor::zeros([1, 1], opts);
        let b = Tensor::zeros([1], opts);
        let mut k =
            Kfac::new(KfacParams { cold_iter: 2, max_grad_norm: 1.0, ..params() }, &[(w.shallow_clone(), b)], &[]);
        let grads = [Tensor::from_slice(&[3.0f32]).view([1, 1]), Tensor::from_slice(&[4.0f32])];
        // ‖g‖ = 5 → clipped to norm 1: (0.6, 0.8); buffer 0.6, step −0.1·0.6; then buffer 0.9·0.6 + 0.6.
        assert!(k.step(&grads, 0.1).unwrap().cold);
        assert!((w.double_value(&[0, 0]) + 0.06).abs() < 1e-6);
        k.step(&grads, 0.1).unwrap();
        assert!((w.double_value(&[0, 0]) + 0.06 + 0.1 * (0.54 + 0.6)).abs() < 1e-5);
        assert!(!k.step(&grads, 0.1).unwrap().cold, "the third step is natural");
    }
}
