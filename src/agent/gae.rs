//! Generalised advantage estimation (Schulman et al. 2016) over a time-major rollout, with the
//! two ways an episode can end kept apart:
//! - **terminated** (a true terminal state): nothing is bootstrapped, the value after it is 0;
//! - **truncated** (a time limit or an unstable-physics cut): the episode would have gone on, so
//!   the step bootstraps on V(final observation) — the value of the state it was cut in.
//!
//! Either way the advantage recursion stops at the episode's end: the next row belongs to a new
//! episode.

/// One rollout in time-major layout: index `t * num_envs + i`.
pub struct GaeInput<'a> {
    /// Envs per step.
    pub num_envs: usize,
    /// r_t (after any reward scaling).
    pub rewards: &'a [f32],
    /// V(s_t) from the rollout.
    pub values: &'a [f32],
    /// The value the step bootstraps on, V(s_{t+1}) of the same episode: V(next obs) when the
    /// episode goes on, V(final obs) when it was truncated; ignored when terminated.
    pub next_values: &'a [f32],
    /// The episode ended at this step because of a terminal state.
    pub terminated: &'a [bool],
    /// The episode was cut at this step (time limit, unstable physics); an episode that is both
    /// terminated and truncated counts as terminated.
    pub truncated: &'a [bool],
}

/// Writes the advantages and the returns (advantages + values), each as long as the rollout.
///
/// δ_t = r_t + γ·(1 − terminated_t)·V_next,t − V(s_t);
/// A_t = δ_t + γλ·(1 − ended_t)·A_{t+1}, ended_t = terminated_t or truncated_t.
///
/// # Panics
/// When the arrays differ in length or the length is not a multiple of `num_envs`.
pub fn compute_gae(input: &GaeInput<'_>, gamma: f32, lambda: f32, adv: &mut [f32], returns: &mut [f32]) {
    let n = input.num_envs;
    let len = input.rewards.len();
    assert!(n > 0 && len.is_multiple_of(n), "rollout length {len} is not a multiple of {n} envs");
    for s in [
        input.values.len(),
        input.next_values.len(),
        input.terminated.len(),
        input.truncated.len(),
        adv.len(),
        returns.len(),
    ] {
        assert_eq!(s, len, "rollout arrays differ in length");
    }
    let steps = len / n;
    for i in 0..n {
        let mut last = 0.0f32;
        for t in (0..steps).rev() {
            let k = t * n + i;
            let bootstrap = if input.terminated[k] { 0.0 } else { input.next_values[k] };
            let delta = input.rewards[k] + gamma * bootstrap - input.values[k];
            let carry = if input.terminated[k] || input.truncated[k] { 0.0 } else { last };
            last = delta + gamma * lambda * carry;
            adv[k] = last;
        }
    }
    for ((r, a), v) in returns.iter_mut().zip(adv.iter()).zip(input.values) {
        *r = a + v;
    }
}

/// Fraction of the variance of `returns` that `values` explain: 1 − Var(returns − values) /
/// Var(returns) (NaN when the returns are constant).
pub fn explained_variance(values: &[f32], returns: &[f32]) -> f64 {
    let n = returns.len().max(1) as f64;
    let var = |xs: &[f64]| {
        let m = xs.iter().sum::<f64>() / n;
        xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n
    };
    let r: Vec<f64> = returns.iter().map(|&x| f64::from(x)).collect();
    let d: Vec<f64> = returns.iter().zip(values).map(|(&y, &v)| f64::from(y - v)).collect();
    let vr = var(&r);
    if vr == 0.0 {
        f64::NAN
    } else {
        1.0 - var(&d) / vr
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two envs, three steps, γ = 0.9, λ = 0.8. Env 0 is truncated at t = 1 (bootstraps on
    /// V(final) = 5) and then runs on; env 1 terminates at t = 0 and runs on. Hand-computed.
    #[test]
    fn gae_matches_a_hand_computed_case_with_truncation_and_termination() {
        let (g, l) = (0.9f32, 0.8f32);
        // t-major: [t0e0, t0e1, t1e0, t1e1, t2e0, t2e1]
        let rewards = [1.0, 2.0, 0.5, 1.0, -1.0, 0.0];
        let values = [0.5, 1.0, 1.5, 0.2, 2.0, 0.4];
        // next_values: t0e0 → V(s1)=1.5; t0e1 terminated (ignored, put 99); t1e0 truncated → V(final)=5;
        // t1e1 → V(s2)=0.4; t2 → V(last obs) = 3 and 0.6.
        let next_values = [1.5, 99.0, 5.0, 0.4, 3.0, 0.6];
        let terminated = [false, true, false, false, false, false];
        let truncated = [false, false, true, false, false, false];
        let (mut adv, mut ret) = ([0.0f32; 6], [0.0f32; 6]);
        compute_gae(
            &GaeInput {
                num_envs: 2,
                rewards: &rewards,
                values: &values,
                next_values: &next_values,
                terminated: &terminated,
                truncated: &truncated,
            },
            g,
            l,
            &mut adv,
            &mut ret,
        );
        // env 0: t2: δ = -1 + 0.9·3 - 2 = -0.3, A = -0.3
        //        t1: δ = 0.5 + 0.9·5 - 1.5 = 3.5, ended → A = 3.5
        //        t0: δ = 1 + 0.9·1.5 - 0.5 = 1.85, A = 1.85 + 0.72·3.5 = 4.37
        // env 1: t2: δ = 0 + 0.9·0.6 - 0.4 = 0.14, A = 0.14
        //        t1: δ = 1 + 0.9·0.4 - 0.2 = 1.16, A = 1.16 + 0.72·0.14 = 1.2608
        //        t0: terminated: δ = 2 - 1 = 1, ended → A = 1
        let want = [4.37, 1.0, 3.5, 1.2608, -0.3, 0.14];
        for (a, w) in adv.iter().zip(want) {
            assert!((a - w).abs() < 1e-5, "{adv:?} vs {want:?}");
        }
        for k in 0..6 {
            assert!((ret[k] - (want[k] + values[k])).abs() < 1e-5);
        }
    }

    #[test]
    fn explained_variance_is_one_for_perfect_values_and_zero_for_the_mean() {
        let r = [1.0, 2.0, 3.0, 4.0];
        assert!((explained_variance(&r, &r) - 1.0).abs() < 1e-12);
        assert!(explained_variance(&[2.5; 4], &r).abs() < 1e-12);
    }
}
