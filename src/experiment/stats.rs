//! Resampling statistics for groups of training sessions: bootstrap confidence intervals of a
//! group's mean and of the difference, ratio and spread ratio of two groups, permutation tests
//! of the difference of means and of spreads, and the sessions per group that would decide a
//! difference. Study reports (`ferrogym study`) use them to decide paper 002's claims.
//!
//! The methods, as the reports state them:
//! - **Intervals** are percentile bootstrap intervals at [`CONFIDENCE`] from [`RESAMPLES`]
//!   resamples; for two groups each is resampled with replacement on its own. The draws come
//!   from a fixed seed, so a report written twice from the same sessions is the same file.
//! - **p-values** are two-sided permutation tests of the difference of means: pool both groups'
//!   sessions, relabel them keeping the group sizes, and count the relabellings whose |difference|
//!   is at least the observed one. With at most [`RESAMPLES`] relabellings all are enumerated
//!   (exact p); otherwise [`RESAMPLES`] random ones are drawn and p = (1 + hits) / (1 + RESAMPLES)
//!   (Phipson & Smyth 2010, "Permutation p-values should never be zero").
//! - **Spread** is compared as Brown & Forsythe (1974) do: the same permutation test on each
//!   session's absolute deviation from its own group's median.
//! - **Sessions to decide** a difference: n = 2 (z₀.₉₇₅ + z₀.₈)² s² / d² per group, the normal
//!   approximation for a two-sided test at α = 0.05 with power 0.8, taking the observed
//!   difference d and the pooled sample standard deviation s as the truth.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The confidence level of every interval.
pub const CONFIDENCE: f64 = 0.95;
/// Bootstrap resamples per interval, and the most relabellings a permutation test enumerates
/// (or draws).
pub const RESAMPLES: usize = 10_000;
/// The seed of every resampling (fixed: a report is reproducible from its sessions).
const SEED: u64 = 0x0036_5eed;
/// z₀.₉₇₅ + z₀.₈: a two-sided test at α = 0.05 with power 0.8.
const Z_ALPHA_POWER: f64 = 1.959_963_984_540_054 + 0.841_621_233_572_914_3;

/// An estimate with its confidence interval [low, high].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// The statistic on the sessions themselves.
    pub estimate: f64,
    /// Lower end of the [`CONFIDENCE`] interval.
    pub low: f64,
    /// Upper end of the [`CONFIDENCE`] interval.
    pub high: f64,
}

impl Interval {
    /// True when the interval lies wholly above or wholly below `x`.
    pub fn excludes(&self, x: f64) -> bool {
        self.low > x || self.high < x
    }
}

fn finite(xs: &[f64]) -> bool {
    xs.iter().all(|x| x.is_finite())
}

fn mean_of(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// Sample standard deviation (n − 1 in the denominator; 0 for one value).
fn sd_of(xs: &[f64]) -> f64 {
    if xs.len() < 2 {
        return 0.0;
    }
    let m = mean_of(xs);
    (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64).sqrt()
}

/// The q-quantile of sorted values, interpolating linearly between order statistics.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let h = q * (sorted.len() - 1) as f64;
    let (i, frac) = (h.floor() as usize, h - h.floor());
    let next = sorted[(i + 1).min(sorted.len() - 1)];
    sorted[i] + frac * (next - sorted[i])
}

/// One resample of `xs` with replacement, reduced by `stat`.
fn resample(xs: &[f64], rng: &mut ChaCha8Rng, buf: &mut Vec<f64>, stat: fn(&[f64]) -> f64) -> f64 {
    buf.clear();
    buf.extend((0..xs.len()).map(|_| xs[rng.gen_range(0..xs.len())]));
    stat(buf)
}

/// The percentile interval of `draws` around `estimate`. A draw without a value (a ratio over a
/// resample whose denominator is 0) sorts above every value; None when an end of the interval
/// falls on one.
fn percentile_interval(estimate: f64, draws: Vec<f64>) -> Option<Interval> {
    let mut draws: Vec<f64> = draws.into_iter().map(|d| if d.is_nan() { f64::INFINITY } else { d }).collect();
    draws.sort_by(f64::total_cmp);
    let tail = (1.0 - CONFIDENCE) / 2.0;
    let (low, high) = (quantile(&draws, tail), quantile(&draws, 1.0 - tail));
    (low.is_finite() && high.is_finite()).then_some(Interval { estimate, low, high })
}

/// Bootstrap interval of a statistic of one group (None when empty or not all finite).
fn one_group(xs: &[f64], stat: fn(&[f64]) -> f64) -> Option<Interval> {
    if xs.is_empty() || !finite(xs) {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let mut buf = Vec::with_capacity(xs.len());
    let draws = (0..RESAMPLES).map(|_| resample(xs, &mut rng, &mut buf, stat)).collect();
    percentile_interval(stat(xs), draws)
}

/// Bootstrap interval of `combine(stat(a), stat(b))`, each group resampled on its own.
fn two_groups(a: &[f64], b: &[f64], stat: fn(&[f64]) -> f64, combine: fn(f64, f64) -> f64) -> Option<Interval> {
    if a.is_empty() || b.is_empty() || !finite(a) || !finite(b) {
        return None;
    }
    let estimate = combine(stat(a), stat(b));
    if !estimate.is_finite() {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let (mut ba, mut bb) = (Vec::with_capacity(a.len()), Vec::with_capacity(b.len()));
    let draws = (0..RESAMPLES)
        .map(|_| {
            let x = resample(a, &mut rng, &mut ba, stat);
            combine(x, resample(b, &mut rng, &mut bb, stat))
        })
        .collect();
    percentile_interval(estimate, draws)
}

/// The mean of `xs` with its bootstrap interval (None when empty or not all finite).
pub fn mean_interval(xs: &[f64]) -> Option<Interval> {
    one_group(xs, mean_of)
}

/// mean(a) − mean(b) with its bootstrap interval.
pub fn difference_interval(a: &[f64], b: &[f64]) -> Option<Interval> {
    two_groups(a, b, mean_of, |x, y| x - y)
}

/// mean(a) / mean(b) with its bootstrap interval (None when a resample's mean of b is 0).
pub fn ratio_interval(a: &[f64], b: &[f64]) -> Option<Interval> {
    // Every resample's mean of b keeps b's sign only when all of b's values share it.
    if !(b.iter().all(|&x| x > 0.0) || b.iter().all(|&x| x < 0.0)) {
        return None;
    }
    two_groups(a, b, mean_of, |x, y| x / y)
}

/// sd(a) / sd(b) (sample standard deviations) with its bootstrap interval; None with fewer than
/// two sessions in a group, when b's sessions are all equal, or when so many resamples of b are
/// (three sessions: one in nine) that the interval has no upper end.
pub fn sd_ratio_interval(a: &[f64], b: &[f64]) -> Option<Interval> {
    if a.len() < 2 || b.len() < 2 {
        return None;
    }
    two_groups(a, b, sd_of, |x, y| x / y)
}

/// C(n, k), saturating at `cap + 1`.
fn choose_capped(n: usize, k: usize, cap: usize) -> usize {
    let k = k.min(n - k);
    let mut c: u128 = 1;
    for i in 0..k {
        c = c * (n - i) as u128 / (i + 1) as u128;
        if c > cap as u128 {
            return cap + 1;
        }
    }
    c as usize
}

/// Two-sided permutation p-value of mean(a) − mean(b) (None when a group is empty or a value is
/// not finite).
pub fn permutation_p(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.is_empty() || b.is_empty() || !finite(a) || !finite(b) {
        return None;
    }
    let pooled: Vec<f64> = a.iter().chain(b).copied().collect();
    let (n, total) = (a.len(), pooled.iter().sum::<f64>());
    let diff = |sum_a: f64| sum_a / n as f64 - (total - sum_a) / b.len() as f64;
    let observed = diff(a.iter().sum()).abs();
    // Relabellings whose |difference| ties the observed one count as hits; allow for rounding.
    let tie = 1e-12 * (1.0 + observed.abs() + pooled.iter().map(|x| x.abs()).fold(0.0, f64::max));
    let hit = |sum_a: f64| diff(sum_a).abs() >= observed - tie;
    let m = pooled.len();
    let count = choose_capped(m, n, RESAMPLES);
    if count <= RESAMPLES && m < 64 {
        // Every subset of n of the m sessions, as bit masks in increasing order (Gosper's hack).
        let (mut set, mut hits, mut all) = ((1u64 << n) - 1, 0usize, 0usize);
        while set < (1u64 << m) {
            let sum_a: f64 = (0..m).filter(|i| set >> i & 1 == 1).map(|i| pooled[i]).sum();
            hits += usize::from(hit(sum_a));
            all += 1;
            let c = set & set.wrapping_neg();
            let r = set + c;
            set = (((r ^ set) >> 2) / c) | r;
        }
        return Some(hits as f64 / all as f64);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let mut idx: Vec<usize> = (0..m).collect();
    let mut hits = 0usize;
    for _ in 0..RESAMPLES {
        // A random n-subset: the first n of a partial Fisher–Yates shuffle.
        for i in 0..n {
            let j = rng.gen_range(i..m);
            idx.swap(i, j);
        }
        hits += usize::from(hit(idx[..n].iter().map(|&i| pooled[i]).sum()));
    }
    Some((1 + hits) as f64 / (1 + RESAMPLES) as f64)
}

fn median_of(xs: &[f64]) -> f64 {
    let mut s = xs.to_vec();
    s.sort_by(f64::total_cmp);
    quantile(&s, 0.5)
}

/// Brown–Forsythe permutation p-value for equal spreads: [`permutation_p`] on each value's
/// absolute deviation from its group's median.
pub fn spread_p(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() < 2 || b.len() < 2 || !finite(a) || !finite(b) {
        return None;
    }
    let dev = |xs: &[f64]| {
        let med = median_of(xs);
        xs.iter().map(|x| (x - med).abs()).collect::<Vec<f64>>()
    };
    permutation_p(&dev(a), &dev(b))
}

/// Sessions per group at which a two-sided test at α = 0.05 would detect the observed difference
/// of means with power 0.8 (see the module doc); None with fewer than two sessions in a group or
/// no difference.
pub fn sessions_to_decide(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() < 2 || b.len() < 2 || !finite(a) || !finite(b) {
        return None;
    }
    let d = mean_of(a) - mean_of(b);
    let pooled_var = ((a.len() - 1) as f64 * sd_of(a).powi(2) + (b.len() - 1) as f64 * sd_of(b).powi(2))
        / (a.len() + b.len() - 2) as f64;
    (d != 0.0).then(|| (2.0 * Z_ALPHA_POWER.powi(2) * pooled_var / (d * d)).ceil().max(2.0))
}

#[cfg(test)]
mod tests;
