//! Measuring a teacher's reaction delay from their feedback, so that credit can be given
//! to the moves they were judging ([`tamer_learner::config::CreditConfig::fitted_to`]).
//!
//! A feedback at time `t` judged the step on screen at `t - d` for the person's delay `d`.
//! For each candidate delay, pair every feedback value with the oracle's verdict on the
//! step shown that long before it; the delay at which the two agree best (Pearson
//! correlation) is the person's. It needs an oracle, which both environments have, and no
//! knowledge of the person.

use crate::Oracle;
use statrs::statistics::Statistics;
use tamer_learner::FeedbackEvent;

/// A step as the teacher saw it: shown from `time` until the next step's time.
#[derive(Clone, Debug, PartialEq)]
struct ShownStep {
    time: f64,
    observation: Vec<f64>,
    action: usize,
}

/// What a practice block showed and heard, in order: the input of the delay fit.
#[derive(Clone, Debug, Default)]
pub struct PracticeLog {
    steps: Vec<ShownStep>,
    events: Vec<FeedbackEvent>,
}

impl PracticeLog {
    /// The agent took `action` in `observation`, shown from `time`.
    pub fn record_step(&mut self, time: f64, observation: &[f64], action: usize) {
        self.steps.push(ShownStep {
            time,
            observation: observation.to_vec(),
            action,
        });
    }

    /// The teacher gave `event`.
    pub fn record_feedback(&mut self, event: FeedbackEvent) {
        self.events.push(event);
    }

    /// Feedback events recorded.
    pub fn feedback_events(&self) -> usize {
        self.events.len()
    }

    /// The teacher's reaction delay, trying delays up to 2 s; see [`fit_reaction_delay`]
    /// for when there is none.
    pub fn fit(&self, oracle: &dyn Oracle) -> Option<DelayFit> {
        fit_reaction_delay(&self.steps, &self.events, oracle)
    }
}

/// The measured delay and how sure it is.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DelayFit {
    /// Seconds from a step's display to the feedback about it: the middle of the run of
    /// delays around the best whose agreement is within 10% of it.
    pub delay: f64,
    /// Correlation of feedback and verdict at that delay.
    pub correlation: f64,
    /// Feedback events it was measured from.
    pub events: usize,
}

/// Candidate delays are tried every this many seconds.
const RESOLUTION: f64 = 0.01;

/// Fewest events a fit is made from; below that the caller keeps its default window.
pub const MIN_EVENTS: usize = 20;

/// Longest reaction delay a practice fit considers, seconds.
const MAX_FITTED_DELAY: f64 = 2.0;

/// Fits the reaction delay, trying delays from 0 to [`MAX_FITTED_DELAY`] seconds. `None` when there
/// are fewer than [`MIN_EVENTS`] events after the first step, or the feedback agrees with
/// the oracle at no delay (a correlation of at most 0).
fn fit_reaction_delay(
    steps: &[ShownStep],
    events: &[FeedbackEvent],
    oracle: &dyn Oracle,
) -> Option<DelayFit> {
    let first = steps.first()?.time;
    let events: Vec<&FeedbackEvent> = events.iter().filter(|e| e.time >= first).collect();
    if events.len() < MIN_EVENTS {
        return None;
    }
    let verdicts: Vec<f64> = steps
        .iter()
        .map(|s| oracle.judge(&s.observation, s.action))
        .collect();
    let values: Vec<f64> = events.iter().map(|e| e.value).collect();
    let candidates = (MAX_FITTED_DELAY / RESOLUTION).floor() as usize + 1;
    let agreement: Vec<f64> = (0..candidates)
        .map(|i| {
            let delay = i as f64 * RESOLUTION;
            let judged: Vec<f64> = events
                .iter()
                .map(|e| {
                    let shown = steps.partition_point(|s| s.time <= e.time - delay);
                    verdicts[shown.max(1) - 1]
                })
                .collect();
            correlation(&values, &judged)
        })
        .collect();
    let peak = (0..candidates).fold(0, |b, i| if agreement[i] > agreement[b] { i } else { b });
    let best = agreement[peak];
    if best.is_nan() || best <= 0.0 {
        return None;
    }
    let close = |i: usize| agreement[i] >= 0.9 * best;
    let low = (0..=peak)
        .rev()
        .take_while(|&i| close(i))
        .last()
        .unwrap_or(peak);
    let high = (peak..candidates)
        .take_while(|&i| close(i))
        .last()
        .unwrap_or(peak);
    let middle = (low + high) as f64 / 2.0;
    Some(DelayFit {
        delay: middle * RESOLUTION,
        correlation: best,
        events: events.len(),
    })
}

/// Pearson correlation; 0 when either side is constant.
fn correlation(x: &[f64], y: &[f64]) -> f64 {
    let r = x.covariance(y) / (x.std_dev() * y.std_dev());
    if r.is_finite() { r } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Approves action 0 and disapproves action 1.
    struct Likes0;
    impl Oracle for Likes0 {
        fn judge(&self, _: &[f64], action: usize) -> f64 {
            if action == 0 { 2.0 } else { -2.0 }
        }
    }

    /// 10 steps/s with a pseudo-random action per step, and feedback on every third step
    /// `delay` seconds after it was shown.
    fn session(delay: f64, events: usize) -> (Vec<ShownStep>, Vec<FeedbackEvent>) {
        let steps: Vec<ShownStep> = (0..events * 3 + 10)
            .map(|i| ShownStep {
                time: i as f64 * 0.1,
                observation: vec![0.0],
                action: (i * 7 + i / 3) % 5 % 2,
            })
            .collect();
        let feedback = (0..events)
            .map(|j| {
                let s = &steps[j * 3];
                FeedbackEvent {
                    value: Likes0.judge(&s.observation, s.action),
                    time: s.time + delay,
                }
            })
            .collect();
        (steps, feedback)
    }

    #[test]
    fn the_delay_is_the_middle_of_the_judged_steps_display() {
        // Feedback 0.45 s after a step shown for 0.1 s: any lag in (0.35, 0.45] finds it.
        let (steps, events) = session(0.45, 40);
        let fit = fit_reaction_delay(&steps, &events, &Likes0).unwrap();
        assert!((fit.delay - 0.4).abs() <= 0.011, "{fit:?}");
        assert!(fit.correlation > 0.99, "{fit:?}");
        assert_eq!(fit.events, 40);
    }

    #[test]
    fn too_few_or_unrelated_events_give_no_fit() {
        let (steps, events) = session(0.3, MIN_EVENTS - 1);
        assert_eq!(fit_reaction_delay(&steps, &events, &Likes0), None);
        let (steps, mut events) = session(0.3, 40);
        for e in &mut events {
            e.value = 1.0;
        }
        assert_eq!(fit_reaction_delay(&steps, &events, &Likes0), None);
    }
}
