//! Sparse convex programmes built row by row — a linear cost, a diagonal quadratic on chosen
//! variables, equality and ≤ rows — solved by Clarabel's interior-point method.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT};

/// A row: (variable, coefficient) terms and the right-hand side.
pub type Row = (Vec<(usize, f64)>, f64);

/// Minimise Σ qᵢ xᵢ + ½ Σ dᵢ xᵢ² subject to `eq` rows (= rhs) and `le` rows (≤ rhs).
#[derive(Clone, Debug, Default)]
pub struct SparseQp {
    /// Linear cost per variable.
    pub q: Vec<f64>,
    /// Diagonal of the quadratic cost per variable (≥ 0).
    pub p_diag: Vec<f64>,
    /// Equality rows.
    pub eq: Vec<Row>,
    /// Inequality rows (terms · x ≤ rhs).
    pub le: Vec<Row>,
}

impl SparseQp {
    /// A new variable with linear `cost`; its index.
    pub fn var(&mut self, cost: f64) -> usize {
        self.q.push(cost);
        self.p_diag.push(0.0);
        self.q.len() - 1
    }

    /// `n` new variables of linear `cost` each; their indices.
    pub fn vars(&mut self, n: usize, cost: f64) -> Vec<usize> {
        (0..n).map(|_| self.var(cost)).collect()
    }

    /// lo ≤ x_v ≤ hi.
    pub fn bound(&mut self, v: usize, lo: f64, hi: f64) {
        self.le.push((vec![(v, 1.0)], hi));
        self.le.push((vec![(v, -1.0)], -lo));
    }

    /// The minimiser, or None when the solver did not reach one in `max_iter` iterations (or
    /// found the programme infeasible).
    pub fn solve(&self, max_iter: u32) -> Option<Vec<f64>> {
        let n = self.q.len();
        let (mut ri, mut ci, mut vals, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (r, (terms, rhs)) in self.eq.iter().chain(self.le.iter()).enumerate() {
            for &(c, v) in terms {
                ri.push(r);
                ci.push(c);
                vals.push(v);
            }
            b.push(*rhs);
        }
        let a = CscMatrix::new_from_triplets(b.len(), n, ri, ci, vals);
        let idx: Vec<usize> = (0..n).collect();
        let p = CscMatrix::new_from_triplets(n, n, idx.clone(), idx, self.p_diag.clone());
        let cones = [ZeroConeT(self.eq.len()), NonnegativeConeT(self.le.len())];
        let settings = DefaultSettingsBuilder::default().verbose(false).max_iter(max_iter).build().ok()?;
        let mut solver = DefaultSolver::new(&p, &self.q, &a, &b, &cones, settings).ok()?;
        solver.solve();
        matches!(solver.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved)
            .then(|| solver.solution.x.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::SparseQp;

    #[test]
    fn solves_a_small_lp_and_qp_to_their_closed_forms() {
        // min −x − 2y s.t. x + y ≤ 4, x ≤ 3, y ≤ 2, x, y ≥ 0: the vertex (2, 2).
        let mut lp = SparseQp::default();
        let (x, y) = (lp.var(-1.0), lp.var(-2.0));
        lp.le.push((vec![(x, 1.0), (y, 1.0)], 4.0));
        lp.bound(x, 0.0, 3.0);
        lp.bound(y, 0.0, 2.0);
        let s = lp.solve(100).expect("solved");
        assert!((s[x] - 2.0).abs() < 1e-6 && (s[y] - 2.0).abs() < 1e-6, "{s:?}");
        // min ½(x² + y²) s.t. x + y = 2: (1, 1).
        let mut qp = SparseQp::default();
        let (x, y) = (qp.var(0.0), qp.var(0.0));
        qp.p_diag[x] = 1.0;
        qp.p_diag[y] = 1.0;
        qp.eq.push((vec![(x, 1.0), (y, 1.0)], 2.0));
        let s = qp.solve(100).expect("solved");
        assert!((s[x] - 1.0).abs() < 1e-6 && (s[y] - 1.0).abs() < 1e-6, "{s:?}");
        // Infeasible: x ≤ −1 and x ≥ 1.
        let mut bad = SparseQp::default();
        let x = bad.var(1.0);
        bad.bound(x, 1.0, -1.0);
        assert!(bad.solve(100).is_none());
    }
}
