//! Learning curves across training sessions, as paper 002 reports them: mean ± std of the
//! episodic reward against env steps (its Fig. 4) and cumulative regret — the optimal episodic
//! reward minus the episodic reward, summed over the training episodes (its section 5.1).

/// Mean episodic return of the episodes ending in each of `bins` equal step intervals of
/// [0, total_steps], at the interval's end; an interval without episodes repeats the last value
/// (intervals before the first episode are left out).
pub fn binned_returns(episodes: &[(u64, f64)], total_steps: u64, bins: usize) -> Vec<(f64, f64)> {
    let width = total_steps as f64 / bins as f64;
    let mut sums = vec![(0.0f64, 0usize); bins];
    for &(s, r) in episodes {
        let b = ((s as f64 / width).ceil() as usize).clamp(1, bins) - 1;
        sums[b].0 += r;
        sums[b].1 += 1;
    }
    let mut out = Vec::new();
    let mut last = None;
    for (b, (sum, n)) in sums.into_iter().enumerate() {
        if n > 0 {
            last = Some(sum / n as f64);
        }
        if let Some(v) = last {
            out.push(((b + 1) as f64 * width, v));
        }
    }
    out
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
            let m = ys.iter().sum::<f64>() / ys.len() as f64;
            let v = ys.iter().map(|y| (y - m).powi(2)).sum::<f64>() / ys.len() as f64;
            (x, m, v.sqrt())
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
    fn regret_sums_the_shortfall_from_the_optimum() {
        let eps = [(100, 60.0), (300, 90.0), (300, 100.0)];
        let c = cumulative_regret(&eps, 100.0, 400, 2);
        assert_eq!(c, vec![(200.0, 40.0), (400.0, 50.0)]);
    }

    #[test]
    fn mean_and_std_across_curves() {
        let m = mean_std(&[vec![(1.0, 2.0), (2.0, 4.0)], vec![(1.0, 4.0), (2.0, 4.0)]]);
        assert_eq!(m, vec![(1.0, 3.0, 1.0), (2.0, 4.0, 0.0)]);
        assert_eq!(first_reaching(&[(1.0, 2.0), (2.0, 5.0)], 4.0), Some(2.0));
    }
}
