use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::*;

fn normal(n: usize, mean: f64, sd: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let d = Normal::new(mean, sd).unwrap();
    (0..n).map(|_| d.sample(&mut rng)).collect()
}

#[test]
fn quantiles_interpolate_between_order_statistics() {
    assert_eq!(quantile(&[0.0, 1.0, 2.0, 3.0], 0.5), 1.5);
    assert_eq!(quantile(&[0.0, 1.0, 2.0, 3.0], 0.0), 0.0);
    assert_eq!(quantile(&[0.0, 1.0, 2.0, 3.0], 1.0), 3.0);
    assert_eq!(quantile(&[7.0], 0.3), 7.0);
}

#[test]
fn a_constant_group_has_a_point_interval_and_bad_input_none() {
    let i = mean_interval(&[4.0; 6]).unwrap();
    assert_eq!((i.estimate, i.low, i.high), (4.0, 4.0, 4.0));
    assert!(mean_interval(&[]).is_none());
    assert!(mean_interval(&[1.0, f64::NAN]).is_none());
    assert!(difference_interval(&[1.0], &[]).is_none());
    assert!(ratio_interval(&[1.0], &[1.0, -1.0]).is_none());
    assert!(sd_ratio_interval(&[1.0], &[1.0, 2.0]).is_none());
    // Three sessions: one resample in nine has no spread, more than the 2.5 % tail.
    assert!(sd_ratio_interval(&[1.0, 2.0, 4.0], &[1.0, 2.0, 3.0]).is_none());
    // Six: one in 7776, so the interval has ends.
    assert!(sd_ratio_interval(&[1.0, 2.0, 4.0, 0.0, 3.0, 9.0], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).is_some());
}

#[test]
fn the_mean_interval_has_the_normal_width_for_a_large_normal_sample() {
    // n = 400 from N(10, 2): the interval is close to mean ± 1.96 s / √n.
    let xs = normal(400, 10.0, 2.0, 1);
    let i = mean_interval(&xs).unwrap();
    let half = 1.96 * sd_of(&xs) / 20.0;
    assert!((i.estimate - mean_of(&xs)).abs() < 1e-12);
    assert!(((i.high - i.low) / 2.0 - half).abs() < 0.1 * half, "{i:?} vs ±{half}");
    assert!(i.low < i.estimate && i.estimate < i.high);
}

#[test]
fn the_intervals_cover_the_true_mean_and_difference_about_95_percent_of_the_time() {
    // 400 experiments of 30 sessions from N(5, 2) and 25 from N(3, 1): the percentile bootstrap
    // covers slightly less than nominally at this n; 90–99 % is what it should do.
    let (mut cover_mean, mut cover_diff) = (0, 0);
    for k in 0..400 {
        let a = normal(30, 5.0, 2.0, 100 + k);
        let b = normal(25, 3.0, 1.0, 10_000 + k);
        cover_mean += usize::from(!mean_interval(&a).unwrap().excludes(5.0));
        cover_diff += usize::from(!difference_interval(&a, &b).unwrap().excludes(2.0));
    }
    for (name, c) in [("mean", cover_mean), ("difference", cover_diff)] {
        assert!((360..=396).contains(&c), "{name}: covered {c} of 400");
    }
}

#[test]
fn the_exact_permutation_test_counts_the_relabellings() {
    // 20 ways to split {1..6} into two triples; only {1,2,3} | {4,5,6} and its mirror reach
    // |difference| = 3.
    assert_eq!(permutation_p(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]), Some(0.1));
    // {1,2,4}|{3,5,6} has |d| = 7/3; with the two extreme splits 4 of 20 are at least that far.
    assert_eq!(permutation_p(&[1.0, 2.0, 4.0], &[3.0, 5.0, 6.0]), Some(0.2));
    // Equal groups: every relabelling is at least as far as 0.
    assert_eq!(permutation_p(&[1.0, 2.0], &[2.0, 1.0]), Some(1.0));
    assert!(permutation_p(&[], &[1.0]).is_none());
}

#[test]
fn the_sampled_permutation_test_separates_shifted_groups_and_not_equal_ones() {
    let a = normal(30, 0.0, 1.0, 7);
    let far = normal(30, 3.0, 1.0, 8);
    assert_eq!(permutation_p(&a, &far), Some(1.0 / (1 + RESAMPLES) as f64));
    // Same distribution: over 100 pairs, p < 0.05 about 5 times (binomial 99 % range 0–11).
    let rejections = (0..100)
        .filter(|&k| permutation_p(&normal(30, 0.0, 1.0, 200 + k), &normal(30, 0.0, 1.0, 400 + k)).unwrap() < 0.05)
        .count();
    assert!(rejections <= 11, "{rejections} of 100 rejected");
}

#[test]
fn the_spread_test_and_ratio_see_a_wider_group() {
    let wide = normal(30, 0.0, 4.0, 11);
    let narrow = normal(30, 0.0, 1.0, 12);
    assert!(spread_p(&wide, &narrow).unwrap() < 0.01);
    let r = sd_ratio_interval(&wide, &narrow).unwrap();
    assert!(r.excludes(1.0) && r.low > 2.0 && r.high < 8.0, "{r:?}");
    // The spread test ignores a shift of the mean.
    let shifted: Vec<f64> = normal(30, 0.0, 1.0, 13).iter().map(|x| x + 50.0).collect();
    assert!(spread_p(&shifted, &narrow).unwrap() > 0.05);
}

#[test]
fn sessions_to_decide_follow_the_normal_power_formula() {
    // d = 1, s = 1: n = 2 (1.96 + 0.8416)² = 15.7 → 16 per group.
    let a = [0.0, 2.0, 1.0, 1.0 + 2f64.sqrt() / 2.0, 1.0 - 2f64.sqrt() / 2.0];
    let b: Vec<f64> = a.iter().map(|x| x - 1.0).collect();
    // Sample sd of a: deviations 1, 1, 0, 0.707, 0.707 → Σ² = 3 → s² = 3/4; n = 2·7.849·0.75 = 11.8.
    assert_eq!(sessions_to_decide(&a, &b), Some(12.0));
    assert_eq!(sessions_to_decide(&a, &a), None);
    // A tiny difference against a large spread needs many sessions.
    assert!(sessions_to_decide(&normal(30, 0.0, 10.0, 1), &normal(30, 0.5, 10.0, 2)).unwrap() > 100.0);
}

#[test]
fn ratios_of_means() {
    let r = ratio_interval(&[10.0, 10.0, 10.0], &[2.0, 2.0]).unwrap();
    assert_eq!((r.estimate, r.low, r.high), (5.0, 5.0, 5.0));
    let r = ratio_interval(&normal(30, 50.0, 5.0, 3), &normal(30, 10.0, 1.0, 4)).unwrap();
    assert!(r.low < 5.0 && 5.0 < r.high && r.high - r.low < 1.0, "{r:?}");
}
