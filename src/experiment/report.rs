//! The statistics every report uses, in one place: binning episodes over an x axis, mean ± std
//! (over sessions, over episodes, over curves), cumulative regret, and the first crossing of a
//! level. Paper 002 reports learning as mean ± std of the episodic reward against env steps (its
//! Fig. 4) and as cumulative regret — the optimal episodic reward minus the episodic reward,
//! summed over the training episodes (its section 5.1).

/// Mean and population standard deviation of `xs` (NaN, NaN when empty).
pub fn mean_std_of(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    (mean, (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt())
}

/// The mean of `xs` (None when empty).
pub fn mean(xs: &[f64]) -> Option<f64> {
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

/// The bin of `x` among `bins` equal intervals of [0, span]: bin b holds (b·w, (b+1)·w], with
/// x ≤ 0 in the first and x > span in the last.
fn bin_of(x: f64, width: f64, bins: usize) -> usize {
    ((x / width).ceil() as usize).clamp(1, bins) - 1
}

/// The mean y of the points whose x falls in each of `bins` equal intervals of [0, span] (see
/// [`bin_of`]), None for an interval without points.
pub fn bin_means(points: impl IntoIterator<Item = (f64, f64)>, span: f64, bins: usize) -> Vec<Option<f64>> {
    let width = span / bins as f64;
    let mut sums = vec![(0.0f64, 0usize); bins];
    for (x, y) in points {
        let b = bin_of(x, width, bins);
        sums[b].0 += y;
        sums[b].1 += 1;
    }
    sums.into_iter().map(|(sum, n)| (n > 0).then(|| sum / n as f64)).collect()
}

/// Mean episodic return of the episodes ending in each of `bins` equal step intervals of
/// [0, total_steps], at the interval's end; an interval without episodes repeats the last value
/// (intervals before the first episode are left out).
pub fn binned_returns(episodes: &[(u64, f64)], total_steps: u64, bins: usize) -> Vec<(f64, f64)> {
    let width = total_steps as f64 / bins as f64;
    let means = bin_means(episodes.iter().map(|&(s, r)| (s as f64, r)), total_steps as f64, bins);
    let mut out = Vec::new();
    let mut last = None;
    for (b, m) in means.into_iter().enumerate() {
        last = m.or(last);
        if let Some(v) = last {
            out.push(((b + 1) as f64 * width, v));
        }
    }
    out
}

/// Per bin of [0, span] (at its centre): each session's mean over its points in the bin, then
/// mean ± std over the sessions that have one; bins without any are left out.
pub fn sessions_binned(sessions: &[Vec<(f64, f64)>], span: f64, bins: usize) -> Vec<(f64, f64, f64)> {
    let width = span / bins as f64;
    let per_session: Vec<Vec<Option<f64>>> =
        sessions.iter().map(|points| bin_means(points.iter().copied(), span, bins)).collect();
    (0..bins)
        .filter_map(|b| {
            let means: Vec<f64> = per_session.iter().filter_map(|s| s[b]).collect();
            (!means.is_empty()).then(|| {
                let (m, s) = mean_std_of(&means);
                (0.5 * (b as f64 * width + (b + 1) as f64 * width), m, s)
            })
        })
        .collect()
}

/// Cumulative regret Σ (optimal − return) over the episodes ended by the end of each interval.
pub fn cumulative_regret(episodes: &[(u64, f64)], optimal: f64, total_steps: u64, bins: usize) -> Vec<(f64, f64)> {
    let width = total_steps as f64 / bins as f64;
    let mut sorted = episodes.to_vec();
    sorted.sort_by_key(|e| e.0);
    let (mut acc, mut k) = (0.0, 0);
    (1..=bins)
        .map(|b| {
            let end = b as f64 * width;
            while k < sorted.len() && sorted[k].0 as f64 <= end + 1e-9 {
                acc += optimal - sorted[k].1;
                k += 1;
            }
            (end, acc)
        })
        .collect()
}

/// Pointwise mean and (population) standard deviation of curves sampled at the same x; x values
/// present in only some curves use those curves.
pub fn mean_std(curves: &[Vec<(f64, f64)>]) -> Vec<(f64, f64, f64)> {
    let mut xs: Vec<f64> = curves.iter().flat_map(|c| c.iter().map(|p| p.0)).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    xs.into_iter()
        .map(|x| {
            let ys: Vec<f64> =
                curves.iter().filter_map(|c| c.iter().find(|p| (p.0 - x).abs() < 1e-9).map(|p| p.1)).collect();
            let (m, s) = mean_std_of(&ys);
            (x, m, s)
        })
        .collect()
}

/// First x at which a curve reaches `level`.
pub fn first_reaching(curve: &[(f64, f64)], level: f64) -> Option<f64> {
    curve.iter().find(|p| p.1 >= level).map(|p| p.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_average_the_episodes_that_end_inside_them_and_carry_forward() {
        let eps = [(150, 1.0), (200, 3.0), (650, 10.0)];
        let c = binned_returns(&eps, 800, 4);
        assert_eq!(c, vec![(200.0, 2.0), (400.0, 2.0), (600.0, 2.0), (800.0, 10.0)]);
    }

    #[test]
    fn a_bin_holds_its_right_edge_and_the_span_clamps() {
        // (0, 1], (1, 2]: 1.0 is the first bin's, 0 and 5 (past the span) clamp to the ends.
        let m = bin_means([(0.0, 1.0), (1.0, 3.0), (1.5, 10.0), (5.0, 20.0)], 2.0, 2);
        assert_eq!(m, vec![Some(2.0), Some(15.0)]);
        assert_eq!(bin_means([(0.5, 1.0)], 2.0, 2), vec![Some(1.0), None]);
    }

    #[test]
    fn sessions_are_averaged_per_bin_then_across_sessions() {
        // Session a: bin 0 mean 2, bin 1 mean 4; session b: bin 0 mean 6, no bin 1.
        let a = vec![(0.5, 1.0), (0.7, 3.0), (1.5, 4.0)];
        let b = vec![(0.2, 6.0)];
        assert_eq!(sessions_binned(&[a, b], 2.0, 2), vec![(0.5, 4.0, 2.0), (1.5, 4.0, 0.0)]);
        assert!(sessions_binned(&[], 2.0, 2).is_empty());
    }

    #[test]
    fn regret_sums_the_shortfall_from_the_optimum() {
        let eps = [(100, 60.0), (300, 90.0), (300, 100.0)];
        let c = cumulative_regret(&eps, 100.0, 400, 2);
        assert_eq!(c, vec![(200.0, 40.0), (400.0, 50.0)]);
    }

    #[test]
    fn mean_and_std_across_curves_and_of_values() {
        let m = mean_std(&[vec![(1.0, 2.0), (2.0, 4.0)], vec![(1.0, 4.0), (2.0, 4.0)]]);
        assert_eq!(m, vec![(1.0, 3.0, 1.0), (2.0, 4.0, 0.0)]);
        assert_eq!(first_reaching(&[(1.0, 2.0), (2.0, 5.0)], 4.0), Some(2.0));
        assert_eq!(mean_std_of(&[1.0, 3.0]), (2.0, 1.0));
        assert!(mean_std_of(&[]).0.is_nan());
        assert_eq!((mean(&[1.0, 2.0]), mean(&[])), (Some(1.5), None));
    }
}
