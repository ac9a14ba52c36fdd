//! Pilot runs: a whole study with simulated participants, to try the protocol, the export
//! and the analysis before anyone is recruited.
//!
//! Participant `k` is a headless session ([`crate::headless`]) whose script is made here:
//! the simulated teacher of `tamer-training` trains every block (the expert person for odd
//! `k`, the novice for even `k`, so a pilot mixes both), and every form is filled in with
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

/// Widest span a number item's random answer is drawn from, from its minimum (an age item
/// of 18-120 gives 18-68).
const NUMBER_SPAN: f64 = 50.0;

/// Share of a post-condition form's items a pilot participant answers afresh after each
/// condition; the others keep their usual answer.
pub const REDRAWN_SHARE: f64 = 0.3;

/// The simulated person of pilot participant `number`.
pub fn pilot_person(number: u32) -> &'static str {
    if number % 2 == 1 { "expert" } else { "novice" }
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
            "person": pilot_person(number), "seed": number, "scorer": scorer
        }}}
    });
    let name = format!("pilot script of participant {number}");
    Script::from_json(&script.to_string(), Path::new(&name), protocol)
}
