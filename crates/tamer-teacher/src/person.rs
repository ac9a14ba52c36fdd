//! Knobs that model how people give feedback, and the two presets.

use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize};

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

/// A simulated person as a script names one: a preset's name (`"expert"`) or the knobs
/// themselves (`{"feedback_probability": 0.2}`, the knobs not given being the expert's),
/// so a pilot can give each participant a person of their own.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum PersonSpec {
    /// `expert` or `novice`.
    Preset(String),
    /// Knobs given one by one.
    Knobs(PersonModel),
}

impl<'de> Deserialize<'de> for PersonSpec {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        // Told apart by hand, so that a misspelt knob is named rather than lost in
        // "did not match any variant".
        match serde_json::Value::deserialize(deserializer)? {
            serde_json::Value::String(name) => Ok(Self::Preset(name)),
            knobs @ serde_json::Value::Object(_) => serde_json::from_value(knobs)
                .map(Self::Knobs)
                .map_err(D::Error::custom),
            other => Err(D::Error::custom(format!(
                "expected a preset's name (expert or novice) or an object of person knobs, \
                 found {other}"
            ))),
        }
    }
}

impl PersonSpec {
    /// The person, checked: an unknown preset or a knob out of range names itself.
    pub fn model(&self) -> Result<PersonModel, String> {
        let model = match self {
            Self::Preset(name) => PersonModel::preset(name)?,
            Self::Knobs(knobs) => knobs.clone(),
        };
        model.validate()?;
        Ok(model)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(json: &str) -> Result<PersonModel, String> {
        serde_json::from_str::<PersonSpec>(json)
            .map_err(|e| e.to_string())?
            .model()
    }

    #[test]
    fn a_person_is_a_presets_name_or_knobs_over_the_expert() {
        assert_eq!(spec(r#""novice""#), Ok(PersonModel::novice()));
        let knobs = spec(r#"{"feedback_probability": 0.6, "wrong_sign_probability": 0.2}"#);
        let want = PersonModel {
            feedback_probability: 0.6,
            wrong_sign_probability: 0.2,
            ..PersonModel::expert()
        };
        assert_eq!(knobs, Ok(want));
    }

    #[test]
    fn a_misspelt_knob_an_unknown_preset_and_a_knob_out_of_range_name_themselves() {
        let misspelt = spec(r#"{"feedback_probabilty": 0.6}"#).unwrap_err();
        assert!(misspelt.contains("feedback_probabilty"), "{misspelt}");
        let preset = spec(r#""teacher""#).unwrap_err();
        assert!(preset.contains("expert or novice"), "{preset}");
        let range = spec(r#"{"wrong_sign_probability": 1.5}"#).unwrap_err();
        assert!(
            range.contains("teacher.wrong_sign_probability is 1.5"),
            "{range}"
        );
        let number = spec("3").unwrap_err();
        assert!(number.contains("found 3"), "{number}");
    }
}
