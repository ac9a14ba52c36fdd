//! Pilot runs: a whole study with simulated participants, to try the protocol, the export
//! and the analysis before anyone is recruited.
//!
//! Participant `k` is a headless session ([`crate::headless`]) whose script is made here:
//! the simulated teacher of `tamer-training` trains every block (the expert person for odd
//! `k`, the novice for even `k`, so a pilot mixes both, each with a skill of their own:
//! [`PilotPerson`]), and every form is filled in with
//! answers drawn at random from each item's own scale, seeded by the protocol seed and `k`.
//! A choice item takes one of its first two choices, so that the covariates of a dozen
//! participants (gender, race, education) stay estimable beside one another. A person
//! answers a post-condition form much as they answered it last time: each participant has
//! one set of answers, and after each condition a share ([`REDRAWN_SHARE`]) of its items is
//! drawn afresh, so that the participant's random intercept is there to be estimated. The
//! answers carry no effect of the condition: a pilot tests the pipeline and shows the
//! analysis's degrees of freedom, not the study's result.

use crate::headless::{Script, ScriptError, TeacherScorer};
use crate::protocol::Protocol;
use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Map, Value, json};
use std::path::Path;
use tamer_questionnaires::{Instrument, ResponseScale};
use tamer_teacher::PersonModel;

/// Widest span a number item's random answer is drawn from, from its minimum (an age item
/// of 18-120 gives 18-68).
const NUMBER_SPAN: f64 = 50.0;

/// Share of a post-condition form's items a pilot participant answers afresh after each
/// condition; the others keep their usual answer.
pub const REDRAWN_SHARE: f64 = 0.3;

/// How far a pilot participant's skill shifts their preset: at skill `s` (uniform on
/// [-1, 1]) they give feedback `FEEDBACK_RANGE^s` times as often, are wrong
/// `FEEDBACK_RANGE^-s` times as often and react `DELAY_RANGE^-s` times as late. A factor
/// of 3 spans a novice who reacts to one step in twenty and is wrong three times in ten up
/// to an expert who reacts to nine steps in ten; with a narrower span the agents' own seed
/// noise hid who taught them (RESULTS.md, "The paper's replication, simulated").
const FEEDBACK_RANGE: f64 = 3.0;
/// See [`FEEDBACK_RANGE`].
const DELAY_RANGE: f64 = 1.5;

/// The simulated person of a pilot participant: the expert for odd numbers, the novice for
/// even ones, shifted by a skill drawn once per participant. People differ as people, in
/// every condition alike, and not only by the seed of each block: without that, the mixed
/// model's per-participant intercept has nothing to estimate on the agent's score.
#[derive(Clone, Debug, PartialEq)]
pub struct PilotPerson {
    /// `expert` or `novice`.
    pub preset: &'static str,
    /// From -1 (the least able) to 1 (the most), seeded by the protocol seed and number.
    pub skill: f64,
}

impl PilotPerson {
    /// Pilot participant `number` of a protocol with seed `protocol_seed`.
    pub fn of(protocol_seed: u64, number: u32) -> Self {
        // Its own stream, apart from the form answers'.
        let mut rng = ChaCha8Rng::seed_from_u64(
            protocol_seed ^ u64::from(number).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x5EED,
        );
        Self {
            preset: if number % 2 == 1 { "expert" } else { "novice" },
            skill: rng.random_range(-1.0..=1.0),
        }
    }

    /// The person's knobs: the preset's, shifted by the skill.
    pub fn model(&self) -> PersonModel {
        let preset = PersonModel::preset(self.preset).expect("a preset's own name");
        let more = FEEDBACK_RANGE.powf(self.skill);
        let sooner = DELAY_RANGE.powf(self.skill);
        PersonModel {
            feedback_probability: (preset.feedback_probability * more).min(1.0),
            wrong_sign_probability: preset.wrong_sign_probability / more,
            reaction_delay: preset.reaction_delay / sooner,
            ..preset
        }
    }
}

impl std::fmt::Display for PilotPerson {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}, skill {:+.2}", self.preset, self.skill)
    }
}

/// A random valid answer to every item of `instrument`: a Likert point, a slider step, one
/// of a pair, one of the first two choices without free text, or a number.
pub fn random_answers(instrument: &Instrument, rng: &mut ChaCha8Rng) -> Map<String, Value> {
    let mut form = Map::new();
    for item in &instrument.items {
        let answer = match &item.scale {
            ResponseScale::Likert { points } => {
                json!(points.choose(rng).map_or(0, |p| p.value))
            }
            ResponseScale::Slider { min, max, step, .. } => {
                let steps = ((max - min) / step).round() as u64;
                json!(min + step * rng.random_range(0..=steps) as f64)
            }
            ResponseScale::Pairwise { options } => {
                json!(options.choose(rng).map(|o| o.id.clone()))
            }
            ResponseScale::Choice { choices } => {
                let plain: Vec<_> = choices.iter().filter(|c| !c.free_text).take(2).collect();
                json!(plain.choose(rng).map(|c| c.id.clone()))
            }
            ResponseScale::Number { min, max, .. } => {
                let top = max.min(min + NUMBER_SPAN);
                json!(rng.random_range(min.ceil() as i64..=top.floor() as i64))
            }
        };
        form.insert(item.id.clone(), answer);
    }
    form
}

/// The headless script of pilot participant `number` on `protocol`.
pub fn pilot_script(
    protocol: &Protocol,
    number: u32,
    scorer: TeacherScorer,
) -> Result<Script, ScriptError> {
    let mut rng = ChaCha8Rng::seed_from_u64(
        protocol.seed ^ u64::from(number).wrapping_mul(0xD1B5_4A32_D192_ED03),
    );
    let mut answers = Map::new();
    let once = protocol.questionnaires.pre.iter();
    for id in once.chain(&protocol.questionnaires.post_study) {
        answers.insert(
            id.clone(),
            random_answers(&protocol.instrument(id)?, &mut rng).into(),
        );
    }
    let mut usual = Vec::new();
    for id in &protocol.questionnaires.post_condition {
        let instrument = protocol.instrument(id)?;
        let answers = random_answers(&instrument, &mut rng);
        usual.push((id, instrument, answers));
    }
    let mut after = Map::new();
    for spec in &protocol.conditions {
        let mut forms = Map::new();
        for (id, instrument, answers) in &usual {
            let fresh = random_answers(instrument, &mut rng);
            let mut form = answers.clone();
            for (item, answer) in fresh {
                if rng.random_bool(REDRAWN_SHARE) {
                    form.insert(item, answer);
                }
            }
            forms.insert((*id).clone(), form.into());
        }
        after.insert(spec.condition.id().to_owned(), forms.into());
    }
    let scorer = match scorer {
        TeacherScorer::Model => "model",
        TeacherScorer::Bank => "bank",
    };
    let script = json!({
        "answers": answers,
        "answers_after": after,
        "blocks": {"default": {"teacher": {
            "person": PilotPerson::of(protocol.seed, number).model(),
            "seed": number,
            "scorer": scorer
        }}}
    });
    let name = format!("pilot script of participant {number}");
    Script::from_json(&script.to_string(), Path::new(&name), protocol)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pilot_people_keep_their_preset_and_differ_in_skill() {
        let people: Vec<PilotPerson> = (1..=12).map(|n| PilotPerson::of(7, n)).collect();
        assert_eq!(people[0], PilotPerson::of(7, 1), "seeded");
        assert_ne!(
            people[0].skill,
            PilotPerson::of(8, 1).skill,
            "by the protocol seed"
        );
        assert!(people.iter().all(|p| (-1.0..=1.0).contains(&p.skill)));
        let spread = people.iter().map(|p| p.skill).fold(f64::MIN, f64::max)
            - people.iter().map(|p| p.skill).fold(f64::MAX, f64::min);
        assert!(
            spread > 1.0,
            "twelve people span most of the range: {spread}"
        );
        assert_eq!(people[0].preset, "expert");
        assert_eq!(people[1].preset, "novice");
    }

    #[test]
    fn skill_shifts_feedback_rate_error_rate_and_delay() {
        let at = |skill| {
            PilotPerson {
                preset: "novice",
                skill,
            }
            .model()
        };
        assert_eq!(at(0.0), PersonModel::novice());
        let (best, worst) = (at(1.0), at(-1.0));
        assert!((best.feedback_probability - 0.45).abs() < 1e-12);
        assert!((worst.feedback_probability - 0.05).abs() < 1e-12);
        assert!((best.wrong_sign_probability - 0.1 / 3.0).abs() < 1e-12);
        assert!((worst.wrong_sign_probability - 0.30).abs() < 1e-12);
        assert!((best.reaction_delay - 0.4).abs() < 1e-12);
        assert!((worst.reaction_delay - 0.9).abs() < 1e-12);
        assert!(best.validate().is_ok() && worst.validate().is_ok());
    }
}
