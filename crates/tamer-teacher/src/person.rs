//! Knobs that model how people give feedback, and the two presets.

use serde::{Deserialize, Serialize};

/// How a simulated person turns the oracle's verdicts into feedback.
///
/// The paper found end-users gave about twice as much wrong (suboptimal) feedback as the
/// experimenters; the `novice` preset doubles the `expert`'s wrong-sign rate, responds
/// less often, later and less precisely, and its advice is wrong twice as often.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PersonModel {
    /// Probability of giving feedback on a step (sparsity).
    pub feedback_probability: f64,
    /// Mean reaction delay from seeing a step to giving feedback, seconds.
    pub reaction_delay: f64,
    /// Standard deviation of the reaction delay (truncated at 0), seconds.
    pub reaction_delay_sd: f64,
    /// Probability that the feedback has the wrong sign.
    pub wrong_sign_probability: f64,
    /// Standard deviation of Gaussian noise on the magnitude (the result is clipped to
    /// [-2, 2] and keeps its intended sign).
    pub magnitude_noise_sd: f64,
    /// Verdicts weaker than this in magnitude are not worth a reaction.
    pub indifference: f64,
    /// Where the condition takes advice, the share of spoken reactions that advise an
    /// action ("go left") instead of judging the last one.
    pub advice_share: f64,
    /// Probability that advice names a wrong action (one of the others, at random).
    pub wrong_advice_probability: f64,
}

impl Default for PersonModel {
    fn default() -> Self {
        Self::expert()
    }
}

impl PersonModel {
    /// An experimenter who knows the task: frequent, prompt, rarely wrong.
    pub fn expert() -> Self {
        Self {
            feedback_probability: 0.3,
            reaction_delay: 0.25,
            reaction_delay_sd: 0.05,
            wrong_sign_probability: 0.05,
            magnitude_noise_sd: 0.1,
            indifference: 0.2,
            advice_share: 0.5,
            wrong_advice_probability: 0.05,
        }
    }

    /// A first-time end-user: sparser, slower, twice the wrong feedback, noisier.
    pub fn novice() -> Self {
        Self {
            feedback_probability: 0.15,
            reaction_delay: 0.6,
            reaction_delay_sd: 0.2,
            wrong_sign_probability: 0.10,
            magnitude_noise_sd: 0.5,
            indifference: 0.2,
            advice_share: 0.5,
            wrong_advice_probability: 0.10,
        }
    }

    /// The preset with this CLI name (`expert` or `novice`).
    pub fn preset(name: &str) -> Result<Self, String> {
        match name {
            "expert" => Ok(Self::expert()),
            "novice" => Ok(Self::novice()),
            _ => Err(format!("unknown teacher '{name}': choose expert or novice")),
        }
    }

    /// Checks every knob; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        let probabilities = [
            ("feedback_probability", self.feedback_probability),
            ("wrong_sign_probability", self.wrong_sign_probability),
            ("advice_share", self.advice_share),
            ("wrong_advice_probability", self.wrong_advice_probability),
        ];
        for (field, p) in probabilities {
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("teacher.{field} is {p}; it must lie in [0, 1]"));
            }
        }
        let non_negative = [
            ("reaction_delay", self.reaction_delay),
            ("reaction_delay_sd", self.reaction_delay_sd),
            ("magnitude_noise_sd", self.magnitude_noise_sd),
            ("indifference", self.indifference),
        ];
        for (field, x) in non_negative {
            if !(x.is_finite() && x >= 0.0) {
                return Err(format!("teacher.{field} is {x}; it must be a number >= 0"));
            }
        }
        Ok(())
    }
}
