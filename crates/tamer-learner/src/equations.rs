//! The paper's equations, one function each, with hand-worked tests.
//!
//! Section III of the paper: credit weights c_t (after TAMER), the hypersphere
//! distribution of artificial states (Eq. 1), the epsilon schedule (Eq. 2), the label of
//! an artificial state (Eq. 4) and the loss of one feedback tuple (Eq. 3 + 4).

use crate::config::NoiseReading;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// The paper's credit window: the last `steps` pairs recorded at or before the feedback
/// time, each with weight `weight` (the paper: uniform, 1/10 each for 10 pairs).
///
/// `times` are the recorded pairs' times in order; returns `(index, c_t)` pairs.
pub fn step_credit(
    times: &[f64],
    feedback_time: f64,
    steps: usize,
    weight: f64,
) -> Vec<(usize, f64)> {
    let end = times.partition_point(|&t| t <= feedback_time);
    (end.saturating_sub(steps)..end)
        .map(|i| (i, weight))
        .collect()
}

/// Deep TAMER's credit window: the feedback at `t` refers, uniformly, to the moments in
/// `[t - max_delay, t - min_delay]`; experience `i` was on screen from `times[i]` until
/// `times[i + 1]` and gets the fraction of the window it covers. The last one recorded is
/// still on screen, so it covers the window up to its end, which lies past `t` when
/// `min_delay` is negative (a teacher judging the step they see as it appears).
/// Experiences with no overlap are left out.
pub fn time_credit(
    times: &[f64],
    feedback_time: f64,
    min_delay: f64,
    max_delay: f64,
) -> Vec<(usize, f64)> {
    let (lo, hi) = (feedback_time - max_delay, feedback_time - min_delay);
    let width = max_delay - min_delay;
    let mut credited = Vec::new();
    for (i, &start) in times.iter().enumerate() {
        let end = times
            .get(i + 1)
            .copied()
            .unwrap_or(feedback_time.max(hi))
            .max(start);
        let overlap = end.min(hi) - start.max(lo);
        if overlap > 0.0 {
            credited.push((i, overlap / width));
        }
    }
    credited
}

/// The standard deviation of artificial states along one dimension (Eq. 1).
///
/// With [`NoiseReading::StdProportional`] (the paper's prose, our default) it is
/// `c * |s_i|`; with [`NoiseReading::VarianceProportional`] (Eq. 1 read literally, the
/// diagonal as variances) it is `sqrt(c * |s_i|)`. Either way at least `floor`.
pub fn hypersphere_std(s_i: f64, c: f64, reading: NoiseReading, floor: f64) -> f64 {
    let std = match reading {
        NoiseReading::StdProportional => c * s_i.abs(),
        NoiseReading::VarianceProportional => (c * s_i.abs()).sqrt(),
    };
    std.max(floor)
}

/// Draws one artificial state s' ~ N(s, Diag(sigma^2)) (Eq. 1), clipped to the
/// observation bounds. `floors[i]` is the minimum standard deviation of dimension `i`.
#[allow(clippy::too_many_arguments)]
pub fn sample_artificial_state<R: Rng + ?Sized>(
    s: &[f64],
    low: &[f64],
    high: &[f64],
    c: f64,
    reading: NoiseReading,
    floors: &[f64],
    rng: &mut R,
    out: &mut [f64],
) {
    for i in 0..s.len() {
        let std = hypersphere_std(s[i], c, reading, floors[i]);
        let z: f64 = StandardNormal.sample(rng);
        out[i] = (s[i] + std * z).clamp(low[i], high[i]);
    }
}

/// Eq. 2: epsilon = eps_end + (eps_start - eps_end) * exp(-N / eps_decay), where N is the
/// number of training steps taken so far (or of feedback events: `target.decay_counts`).
pub fn epsilon(n: u64, eps_start: f64, eps_end: f64, eps_decay: f64) -> f64 {
    eps_end + (eps_start - eps_end) * (-(n as f64) / eps_decay).exp()
}

/// Eq. 4's label of an artificial state: (1 - epsilon) * H_phi + epsilon * h_t.
pub fn artificial_label(target_prediction: f64, h: f64, epsilon: f64) -> f64 {
    (1.0 - epsilon) * target_prediction + epsilon * h
}

/// Eq. 3 + 4 for one tuple (s_t, a_t, h_t, c_t):
/// c_t * [(H(s_t, a_t) - h_t)^2 + sum_k (H(s', a_t) - label_k)^2].
pub fn tuple_loss(c_t: f64, prediction: f64, h: f64, artificial: &[(f64, f64)]) -> f64 {
    let real = (prediction - h).powi(2);
    let synthetic: f64 = artificial
        .iter()
        .map(|(p, label)| (p - label).powi(2))
        .sum();
    c_t * (real + synthetic)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn step_credit_takes_the_ten_pairs_before_the_feedback_at_a_tenth_each() {
        // Steps every 0.1 s from t = 0.0 to 1.9; feedback at 1.55 s covers the pairs
        // shown at 0.6 .. 1.5 (indices 6..=15), 1/10 each.
        let times: Vec<f64> = (0..20).map(|i| i as f64 * 0.1).collect();
        let credit = step_credit(&times, 1.55, 10, 0.1);
        assert_eq!(
            credit.iter().map(|c| c.0).collect::<Vec<_>>(),
            (6..=15).collect::<Vec<_>>()
        );
        assert!(credit.iter().all(|c| c.1 == 0.1));
        // Only three pairs recorded so far: all three, still 1/10 each.
        assert_eq!(step_credit(&times[..3], 5.0, 10, 0.1).len(), 3);
        // Feedback before any pair: nothing to credit.
        assert!(step_credit(&times, -1.0, 10, 0.1).is_empty());
    }

    #[test]
    fn time_credit_is_the_overlap_with_the_deep_tamer_window() {
        // Experiences shown at 0, 1, 2, 3 s (the last until the feedback at 4 s).
        // Window [4 - 4, 4 - 0.2] = [0, 3.8], width 3.8: experiences 0..2 cover 1 s each
        // (1/3.8), experience 3 covers [3, 3.8] = 0.8 s (0.8/3.8).
        let credit = time_credit(&[0.0, 1.0, 2.0, 3.0], 4.0, 0.2, 4.0);
        let w = |x: f64| x / 3.8;
        assert_eq!(credit.len(), 4);
        for (i, expected) in [(0, w(1.0)), (1, w(1.0)), (2, w(1.0)), (3, w(0.8))] {
            assert_eq!(credit[i].0, i);
            assert!((credit[i].1 - expected).abs() < 1e-12);
        }
        // Feedback at 10 s: [6, 9.8] holds only the last experience, shown 3 .. 10 s.
        let late = time_credit(&[0.0, 1.0, 2.0, 3.0], 10.0, 0.2, 4.0);
        assert_eq!(late.len(), 1);
        assert!((late[0].1 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_window_reaching_past_the_feedback_credits_the_step_still_on_screen() {
        // Steps shown at 0.0, 0.1, 0.2 s; a key pressed at 0.2 s, the moment the last
        // appeared, with the window [0.2 - 0.125, 0.2 + 0.125]: the previous step covers
        // [0.1, 0.2] (0.1 / 0.25) and the step on screen [0.2, 0.325] (0.125 / 0.25).
        let credit = time_credit(&[0.0, 0.1, 0.2], 0.2, -0.125, 0.125);
        let indices: Vec<usize> = credit.iter().map(|c| c.0).collect();
        assert_eq!(indices, vec![0, 1, 2]);
        assert!((credit[0].1 - 0.025 / 0.25).abs() < 1e-12);
        assert!((credit[1].1 - 0.4).abs() < 1e-12);
        assert!((credit[2].1 - 0.5).abs() < 1e-12);
    }

    #[test]
    fn epsilon_follows_equation_2() {
        // 0.05 + 0.85 * e^(-1000/1000) = 0.05 + 0.85 * 0.36787944117144233 = 0.362697525
        assert_eq!(epsilon(0, 0.9, 0.05, 1000.0), 0.9);
        assert!((epsilon(1000, 0.9, 0.05, 1000.0) - 0.362_697_524_995_726).abs() < 1e-12);
        assert!((epsilon(1_000_000, 0.9, 0.05, 1000.0) - 0.05).abs() < 1e-12);
    }

    #[test]
    fn the_label_mixes_target_and_human_as_equation_4_writes_it() {
        // (1 - 0.25) * 0.4 + 0.25 * 2 = 0.3 + 0.5 = 0.8
        assert!((artificial_label(0.4, 2.0, 0.25) - 0.8).abs() < 1e-15);
        assert_eq!(artificial_label(0.4, 2.0, 1.0), 2.0);
        assert_eq!(artificial_label(0.4, 2.0, 0.0), 0.4);
    }

    #[test]
    fn tuple_loss_adds_the_real_and_artificial_terms_weighted_by_c() {
        // 0.1 * [(0.5 - 1)^2 + (0.2 - 0.8)^2 + (1.0 - 0.8)^2] = 0.1 * (0.25 + 0.36 + 0.04)
        let loss = tuple_loss(0.1, 0.5, 1.0, &[(0.2, 0.8), (1.0, 0.8)]);
        assert!((loss - 0.065).abs() < 1e-12);
    }

    #[test]
    fn std_follows_the_chosen_reading_with_a_floor() {
        assert!(
            (hypersphere_std(-0.5, 0.1, NoiseReading::StdProportional, 0.0) - 0.05).abs() < 1e-15
        );
        assert!(
            (hypersphere_std(-0.4, 0.1, NoiseReading::VarianceProportional, 0.0) - 0.2).abs()
                < 1e-15
        );
        assert_eq!(
            hypersphere_std(0.0, 0.1, NoiseReading::StdProportional, 0.0018),
            0.0018
        );
    }

    #[test]
    fn artificial_states_spread_as_eq_1_says_and_never_leave_the_bounds() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (low, high) = ([-1.2, -0.07], [0.6, 0.07]);
        // Near the bounds with a huge c: every sample must still lie inside.
        let mut out = [0.0; 2];
        for _ in 0..10_000 {
            sample_artificial_state(
                &[0.59, -0.069],
                &low,
                &high,
                5.0,
                NoiseReading::StdProportional,
                &[0.0, 0.0],
                &mut rng,
                &mut out,
            );
            assert!((low[0]..=high[0]).contains(&out[0]) && (low[1]..=high[1]).contains(&out[1]));
        }
        // Far from the bounds: sample standard deviation ~ c * |s| = 0.05 and 0.002.
        let n = 20_000;
        let (mut sum, mut sq) = ([0.0; 2], [0.0; 2]);
        for _ in 0..n {
            sample_artificial_state(
                &[-0.5, 0.02],
                &low,
                &high,
                0.1,
                NoiseReading::StdProportional,
                &[0.0, 0.0],
                &mut rng,
                &mut out,
            );
            for i in 0..2 {
                sum[i] += out[i];
                sq[i] += out[i] * out[i];
            }
        }
        for (i, (mean, std)) in [(-0.5, 0.05), (0.02, 0.002)].into_iter().enumerate() {
            let m = sum[i] / n as f64;
            let s = (sq[i] / n as f64 - m * m).sqrt();
            assert!(
                (m - mean).abs() < 3.0 * std / (n as f64).sqrt() * 2.0,
                "dim {i} mean {m}"
            );
            assert!((s / std - 1.0).abs() < 0.03, "dim {i} std {s}");
        }
    }
}
