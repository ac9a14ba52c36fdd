//! How well a head's scores agree with human ratings.
use serde::{Deserialize, Serialize};
use statrs::statistics::Statistics;

/// Labels at least this far from zero count as a verdict in [`sign_agreement`].
pub const VERDICT_THRESHOLD: f64 = 0.5;

/// Held-out figures for one data set, as the training command prints them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SetMetrics {
    /// The set's short name (`movies`, `tweets`, `nyt`, `amazon`, `teacher`, `all rated`).
    pub set: String,
    /// Sentences trained on.
    pub train: usize,
    /// Sentences held out and measured.
    pub test: usize,
    /// Pearson correlation of score and label on the held-out sentences.
    pub pearson_r: f64,
    /// Mean absolute error on the [-2, 2] scale.
    pub mae: f64,
    /// Fraction whose score falls in the label's bin (see [`five_bin`]).
    pub five_bin_accuracy: f64,
    /// Fraction of held-out verdicts (|label| >= 0.5) whose score has the label's sign.
    pub sign_agreement: f64,
}

impl SetMetrics {
    /// Measures predictions against labels.
    pub fn measure(set: &str, train: usize, predictions: &[f64], labels: &[f64]) -> Self {
        Self {
            set: set.to_owned(),
            train,
            test: labels.len(),
            pearson_r: pearson(predictions, labels),
            mae: mean_absolute_error(predictions, labels),
            five_bin_accuracy: five_bin_accuracy(predictions, labels),
            sign_agreement: sign_agreement(predictions, labels),
        }
    }
}

/// Pearson's r; 0 when either side has no variance.
pub fn pearson(x: &[f64], y: &[f64]) -> f64 {
    assert_eq!(x.len(), y.len(), "pearson needs pairs");
    let r = x.covariance(y) / (x.std_dev() * y.std_dev());
    if r.is_finite() { r } else { 0.0 }
}

/// Mean of |prediction - label|.
pub fn mean_absolute_error(predictions: &[f64], labels: &[f64]) -> f64 {
    assert_eq!(predictions.len(), labels.len(), "MAE needs pairs");
    if labels.is_empty() {
        return 0.0;
    }
    predictions
        .iter()
        .zip(labels)
        .map(|(p, l)| (p - l).abs())
        .sum::<f64>()
        / labels.len() as f64
}

/// The paper's five classes (very negative .. very positive = -2 .. 2): a value's nearest
/// integer, clamped to [-2, 2].
pub fn five_bin(value: f64) -> i8 {
    value.round().clamp(-2.0, 2.0) as i8
}

/// Fraction of pairs whose prediction and label fall in the same [`five_bin`].
pub fn five_bin_accuracy(predictions: &[f64], labels: &[f64]) -> f64 {
    assert_eq!(predictions.len(), labels.len(), "accuracy needs pairs");
    if labels.is_empty() {
        return 0.0;
    }
    let hits = predictions
        .iter()
        .zip(labels)
        .filter(|(p, l)| five_bin(**p) == five_bin(**l))
        .count();
    hits as f64 / labels.len() as f64
}

/// Among pairs whose label is a verdict (|label| >= [`VERDICT_THRESHOLD`]), the fraction whose
/// prediction has the same sign (a prediction of exactly 0 counts as wrong); 0 if none.
pub fn sign_agreement(predictions: &[f64], labels: &[f64]) -> f64 {
    assert_eq!(
        predictions.len(),
        labels.len(),
        "sign agreement needs pairs"
    );
    let verdicts: Vec<(f64, f64)> = predictions
        .iter()
        .zip(labels)
        .filter(|(_, l)| l.abs() >= VERDICT_THRESHOLD)
        .map(|(p, l)| (*p, *l))
        .collect();
    if verdicts.is_empty() {
        return 0.0;
    }
    let right = verdicts.iter().filter(|(p, l)| p * l > 0.0).count();
    right as f64 / verdicts.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pearson_on_hand_worked_numbers() {
        // x = [1, 2, 3], y = [2, 4, 5]: means 2 and 11/3; sxy = 3, sxx = 2, syy = 14/3;
        // r = 3 / sqrt(28/3) = 0.981980...
        let r = pearson(&[1.0, 2.0, 3.0], &[2.0, 4.0, 5.0]);
        assert!((r - 0.981_980_506_061_965_7).abs() < 1e-12, "{r}");
        assert_eq!(pearson(&[1.0, 1.0], &[0.0, 3.0]), 0.0);
    }

    #[test]
    fn mae_bins_and_signs_on_hand_worked_numbers() {
        let predictions = [1.4, -0.6, 0.2, 2.7, -0.1];
        let labels = [2.0, -1.0, 0.4, 1.6, 0.9];
        // |errors| = 0.6, 0.4, 0.2, 1.1, 1.0 -> mean 0.66.
        assert!((mean_absolute_error(&predictions, &labels) - 0.66).abs() < 1e-12);
        // bins: (1, 2) (-1, -1) (0, 0) (2, 2) (0, 1) -> 3 of 5.
        assert!((five_bin_accuracy(&predictions, &labels) - 0.6).abs() < 1e-12);
        // verdicts: 2.0, -1.0, 1.6, 0.9 (0.4 is not); right signs: 1.4, -0.6, 2.7 -> 3 of 4.
        assert!((sign_agreement(&predictions, &labels) - 0.75).abs() < 1e-12);
        assert_eq!(five_bin(-2.6), -2);
        assert_eq!(five_bin(0.49), 0);
    }
}
