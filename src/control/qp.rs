//! Box-constrained convex quadratic programmes, solved exactly by a primal active-set method.

use nalgebra::{DMatrix, DVector};

/// Minimises ½ xᵀ H x + gᵀ x over lo ≤ x ≤ hi (H positive definite) by a primal active-set
/// method: Newton steps on the free variables, stopping at the first bound met, releasing the
/// bound variable whose multiplier has the wrong sign until none has. Exact at its end (to
/// rounding), in at most `iters` steps.
pub fn box_qp(
    h: &DMatrix<f64>,
    g: &DVector<f64>,
    lo: &DVector<f64>,
    hi: &DVector<f64>,
    x0: DVector<f64>,
    iters: usize,
) -> DVector<f64> {
    let n = g.len();
    let mut x = DVector::from_fn(n, |i, _| x0[i].clamp(lo[i], hi[i]));
    // 0: free, -1: at lo, +1: at hi.
    let mut state: Vec<i8> = (0..n)
        .map(|i| {
            if x[i] <= lo[i] {
                -1
            } else if x[i] >= hi[i] {
                1
            } else {
                0
            }
        })
        .collect();
    let tol = 1e-12;
    for _ in 0..iters {
        let grad = h * &x + g;
        let free: Vec<usize> = (0..n).filter(|&i| state[i] == 0).collect();
        let mut step = DVector::zeros(n);
        if !free.is_empty() {
            let hff = DMatrix::from_fn(free.len(), free.len(), |a, b| h[(free[a], free[b])]);
            let rhs = DVector::from_fn(free.len(), |a, _| -grad[free[a]]);
            let Some(chol) = hff.cholesky() else { break };
            let d = chol.solve(&rhs);
            for (a, &i) in free.iter().enumerate() {
                step[i] = d[a];
            }
        }
        if step.amax() > 1e-15 {
            // Longest step within the bounds.
            let (mut alpha, mut block) = (1.0, None);
            for &i in &free {
                let lim = if step[i] > 0.0 {
                    (hi[i] - x[i]) / step[i]
                } else if step[i] < 0.0 {
                    (lo[i] - x[i]) / step[i]
                } else {
                    f64::INFINITY
                };
                if lim < alpha {
                    alpha = lim.max(0.0);
                    block = Some(i);
                }
            }
            x += &step * alpha;
            if let Some(i) = block {
                state[i] = if step[i] > 0.0 { 1 } else { -1 };
                x[i] = if step[i] > 0.0 { hi[i] } else { lo[i] };
                continue;
            }
        }
        // At the minimum over the free set: release the worst wrong-signed multiplier.
        let grad = h * &x + g;
        let mut worst = (tol, None);
        for i in 0..n {
            let pull = match state[i] {
                -1 => -grad[i], // at lo, the cost falls going up when grad < 0
                1 => grad[i],
                _ => 0.0,
            };
            if pull > worst.0 {
                worst = (pull, Some(i));
            }
        }
        match worst.1 {
            Some(i) => state[i] = 0,
            None => break,
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unconstrained_minimum_inside_the_box_is_the_newton_solution() {
        let h = DMatrix::from_row_slice(2, 2, &[2.0, 0.5, 0.5, 1.0]);
        let g = DVector::from_vec(vec![-1.0, 0.3]);
        let x =
            box_qp(&h, &g, &DVector::from_element(2, -10.0), &DVector::from_element(2, 10.0), DVector::zeros(2), 50);
        let exact = h.clone().cholesky().unwrap().solve(&(-&g));
        assert!((x - exact).amax() < 1e-12);
    }

    #[test]
    fn a_bound_minimum_satisfies_the_kkt_conditions_and_beats_every_grid_point() {
        // An ill-conditioned 3-variable problem whose minimum has bounds active.
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 0.0, 0.0, 1.0, 3.0, 1e-3, 0.0, 1.0]);
        let h = a.transpose() * &a + DMatrix::identity(3, 3) * 1e-6;
        let g = DVector::from_vec(vec![-3.0, 1.0, -2.0]);
        let (lo, hi) = (DVector::from_element(3, -0.5), DVector::from_element(3, 0.5));
        let x = box_qp(&h, &g, &lo, &hi, DVector::zeros(3), 100);
        let grad = &h * &x + &g;
        let mut at_bound = 0;
        for i in 0..3 {
            assert!(x[i] >= lo[i] - 1e-12 && x[i] <= hi[i] + 1e-12);
            if x[i] <= lo[i] + 1e-12 {
                assert!(grad[i] >= -1e-9, "at lo, the cost must rise going up: {grad}");
                at_bound += 1;
            } else if x[i] >= hi[i] - 1e-12 {
                assert!(grad[i] <= 1e-9, "at hi, the cost must rise going down: {grad}");
                at_bound += 1;
            } else {
                assert!(grad[i].abs() < 1e-9, "free variables are stationary: {grad}");
            }
        }
        assert!(at_bound > 0, "the test must have an active bound");
        let cost = |x: &DVector<f64>| 0.5 * x.dot(&(&h * x)) + g.dot(x);
        let best = cost(&x);
        let steps = 20;
        for i in 0..=steps {
            for j in 0..=steps {
                for k in 0..=steps {
                    let f = |n: usize| -0.5 + n as f64 / steps as f64;
                    let y = DVector::from_vec(vec![f(i), f(j), f(k)]);
                    assert!(cost(&y) >= best - 1e-12);
                }
            }
        }
    }
}
