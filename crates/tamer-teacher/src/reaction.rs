//! Measuring a teacher's reaction delay from their feedback, so that credit can be given
//! to the moves they were judging ([`tamer_learner::config::CreditConfig::fitted_to`]).
//!
//! A feedback at time `t` judged the step on screen at `t - d` for the person's delay `d`,
//! which varies from one press to the next. For each candidate mean and spread of `d`,
//! pair every feedback value with the oracle's verdict it is expected to carry (the steps
//! shown before it, weighted by how likely the delay reached each); the mean at which the
//! two agree best (Pearson correlation) is the person's delay. It needs an oracle, which
//! both environments have, and no knowledge of the person.

use crate::Oracle;
use statrs::distribution::{ContinuousCDF, Normal};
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
    /// Mean seconds from a step's display to the feedback about it, of the delay
    /// distribution that fits best.
    pub delay: f64,
    /// Correlation of feedback and the verdict expected at that delay.
    pub correlation: f64,
    /// Feedback events it was measured from.
    pub events: usize,
}

/// Candidate mean delays are tried every this many seconds.
const RESOLUTION: f64 = 0.01;

/// Candidate spreads (standard deviations) of a person's delay, seconds: from the
/// machine that always judges the same step to a first-time user whose delay varies by
/// three steps at 10 steps/s.
const SPREADS: [f64; 5] = [0.02, 0.05, 0.1, 0.2, 0.3];

/// Fewest events a fit is made from; below that the caller keeps its default window.
pub const MIN_EVENTS: usize = 20;

/// Longest reaction delay a practice fit considers, seconds.
const MAX_FITTED_DELAY: f64 = 2.0;

/// Fits the reaction delay, trying mean delays from 0 to [`MAX_FITTED_DELAY`] seconds,
/// each with every spread in [`SPREADS`]. `None` when there are fewer than [`MIN_EVENTS`]
/// events after the first step, or the feedback agrees with the oracle at no delay (a
/// correlation of at most 0).
///
/// A person's delay varies from press to press, so a feedback is compared with the
/// verdict it is expected to carry: the oracle's verdicts on the steps shown before it,
/// each weighted by the chance that the delay (normal, truncated at 0) fell in that
/// step's display. Comparing with the one step at a fixed lag instead lets a
/// slow, varying teacher's fit land on whichever lag chance favoured.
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
    // (correlation, mean delay) of the best candidate so far; `correlation` is never NaN.
    let mut best = (f64::NEG_INFINITY, 0.0);
    for spread in SPREADS {
        for i in 0..candidates {
            let delay = i as f64 * RESOLUTION;
            let expected: Vec<f64> = events
                .iter()
                .map(|e| expected_verdict(steps, &verdicts, e.time, delay, spread))
                .collect();
            let r = correlation(&values, &expected);
            if r > best.0 {
                best = (r, delay);
            }
        }
    }
    let (correlation, delay) = best;
    if correlation <= 0.0 {
        return None;
    }
    Some(DelayFit {
        delay,
        correlation,
        events: events.len(),
    })
}

/// The verdict a feedback at `time` carries if the person's delay is normal with this
/// mean and spread (truncated at 0): each step shown before `time` weighted by the
/// chance that the delay fell within its display.
fn expected_verdict(
    steps: &[ShownStep],
    verdicts: &[f64],
    time: f64,
    delay: f64,
    spread: f64,
) -> f64 {
    let normal = Normal::new(delay, spread).expect("positive spread");
    // Steps shown earlier than 5 spreads before the mean delay weigh nothing.
    let reach = time - delay - 5.0 * spread;
    let from = steps.partition_point(|s| s.time <= reach).saturating_sub(1);
    let until = steps.partition_point(|s| s.time <= time);
    let (mut weighted, mut total) = (0.0, 0.0);
    for k in from..until {
        // Step k is the one judged when the delay lies in (time - its end, time - its start].
        let shortest = steps
            .get(k + 1)
            .map_or(0.0, |next| (time - next.time).max(0.0));
        let longest = time - steps[k].time;
        let weight = normal.cdf(longest) - normal.cdf(shortest);
        weighted += weight * verdicts[k];
        total += weight;
    }
    if total > 0.0 { weighted / total } else { 0.0 }
}

/// Pearson correlation; 0 when either side is constant.
fn correlation(x: &[f64], y: &[f64]) -> f64 {
    let r = x.covariance(y) / (x.std_dev() * y.std_dev());
    if r.is_finite() { r } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::Distribution;

    /// Approves action 0 and disapproves action 1.
    struct Likes0;
    impl Oracle for Likes0 {
        fn judge(&self, _: &[f64], action: usize) -> f64 {
            if action == 0 { 2.0 } else { -2.0 }
        }
    }

    /// 10 steps/s with a seeded random action per step, and feedback on every third step
    /// `delay` seconds after it was shown.
    fn session(delay: f64, events: usize) -> (Vec<ShownStep>, Vec<FeedbackEvent>) {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let steps: Vec<ShownStep> = (0..events * 3 + 10)
            .map(|i| ShownStep {
                time: i as f64 * 0.1,
                observation: vec![0.0],
                action: rng.random_range(0..2),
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
    fn a_varying_delay_is_fitted_at_its_mean() {
        // A slow, varying person: 0.6 s on average, sd 0.2 s (two steps either way), 80
        // events, in 12 draws. The step judged at a 0.6 s delay is the one shown 0.5-0.6 s
        // before; every fit must land within two steps (0.2 s) of its middle, not on
        // whichever single lag a draw favoured.
        let delays = rand_distr::Normal::new(0.6_f64, 0.2).unwrap();
        for seed in 0..12 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let (steps, _) = session(0.0, 80);
            let events: Vec<FeedbackEvent> = (0..80)
                .map(|j| {
                    let judged = &steps[j * 3 + 10];
                    FeedbackEvent {
                        value: Likes0.judge(&judged.observation, judged.action),
                        time: judged.time + delays.sample(&mut rng).max(0.0),
                    }
                })
                .collect();
            let fit = fit_reaction_delay(&steps, &events, &Likes0).unwrap();
            assert!((fit.delay - 0.55).abs() <= 0.2, "draw {seed}: {fit:?}");
        }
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
