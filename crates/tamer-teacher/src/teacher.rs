//! Teachers: anything that watches the agent and produces feedback events.
//!
//! The seam is [`Teacher::watch`]: a teacher sees each step as it is shown and may answer
//! with a [`TeacherFeedback`], however it makes it (a key press, a phrase scored by the
//! sentiment model). The simulator, the study engine and the learner only see the events.

use crate::{Oracle, PersonModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::collections::BTreeMap;
use std::sync::Arc;
use tamer_learner::FeedbackEvent;

/// One reaction of a teacher.
#[derive(Clone, Debug, PartialEq)]
pub struct TeacherFeedback {
    /// What the learner receives; its time may lie after the step's (reaction delay), and
    /// the caller delivers it when its clock reaches that time.
    pub event: FeedbackEvent,
    /// The oracle's verdict on the step that prompted it (for the study's feedback log).
    pub oracle_value: f64,
    /// What a verbal teacher said, with the time it stopped speaking.
    pub utterance: Option<Utterance>,
    /// The action the phrase advises, when the teacher advised rather than judged.
    pub advice: Option<usize>,
}

/// A spoken phrase.
#[derive(Clone, Debug, PartialEq)]
pub struct Utterance {
    pub text: String,
    /// Seconds on the caller's clock.
    pub onset: f64,
    pub end: f64,
}

/// Anything that watches the agent and gives feedback.
pub trait Teacher {
    /// The agent took `action` in `observation`, shown at `time`; maybe react. An error
    /// means the teacher broke (e.g. its scorer failed), not that it stayed silent.
    fn watch(
        &mut self,
        observation: &[f64],
        action: usize,
        time: f64,
    ) -> Result<Option<TeacherFeedback>, String>;
}

/// Turns a phrase into a feedback value in [-2, 2] (the speech pipeline's sentiment model).
pub trait SentimentScorer {
    /// The score of `text`.
    fn score(&mut self, text: &str) -> Result<f64, String>;
}

impl<T: SentimentScorer + ?Sized> SentimentScorer for Box<T> {
    fn score(&mut self, text: &str) -> Result<f64, String> {
        (**self).score(text)
    }
}

impl<T: SentimentScorer + ?Sized> SentimentScorer for &mut T {
    fn score(&mut self, text: &str) -> Result<f64, String> {
        (**self).score(text)
    }
}

/// A simulated person pressing feedback keys: the oracle's verdict passed through the
/// [`PersonModel`]'s sparsity, delay, wrong signs and magnitude noise.
pub struct SimulatedTeacher {
    oracle: Arc<dyn Oracle>,
    person: PersonModel,
    rng: ChaCha8Rng,
}

/// A person's decision about one step, before it is voiced or keyed.
struct Reaction {
    value: f64,
    oracle_value: f64,
    time: f64,
}

impl SimulatedTeacher {
    /// A teacher with its own seeded randomness.
    pub fn new(oracle: Arc<dyn Oracle>, person: PersonModel, seed: u64) -> Result<Self, String> {
        person.validate()?;
        Ok(Self {
            oracle,
            person,
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }

    fn react(&mut self, observation: &[f64], action: usize, time: f64) -> Option<Reaction> {
        let p = &self.person;
        if self.rng.random::<f64>() >= p.feedback_probability {
            return None;
        }
        let oracle_value = self.oracle.judge(observation, action);
        if oracle_value.abs() < p.indifference {
            return None;
        }
        let noise = Normal::new(0.0, p.magnitude_noise_sd).expect("validated sd");
        let magnitude = (oracle_value.abs() + noise.sample(&mut self.rng)).clamp(0.0, 2.0);
        let wrong = self.rng.random::<f64>() < p.wrong_sign_probability;
        let sign = oracle_value.signum() * if wrong { -1.0 } else { 1.0 };
        let delay = Normal::new(p.reaction_delay, p.reaction_delay_sd).expect("validated sd");
        Some(Reaction {
            value: sign * magnitude,
            oracle_value,
            time: time + delay.sample(&mut self.rng).max(0.0),
        })
    }
}

impl Teacher for SimulatedTeacher {
    fn watch(
        &mut self,
        observation: &[f64],
        action: usize,
        time: f64,
    ) -> Result<Option<TeacherFeedback>, String> {
        Ok(self
            .react(observation, action, time)
            .map(|r| TeacherFeedback {
                event: FeedbackEvent {
                    value: r.value,
                    time: r.time,
                },
                oracle_value: r.oracle_value,
                utterance: None,
                advice: None,
            }))
    }
}

/// Phrases by the rating they mean, from `phrases.json`.
#[derive(Clone, Debug, serde::Deserialize)]
pub struct PhraseBank {
    phrases: Vec<Phrase>,
    clips: Option<ClipFolder>,
}

/// Where a bank's recordings are, as `scripts/make-phrase-clips.sh` wrote them.
#[derive(Clone, Debug, serde::Deserialize)]
pub struct ClipFolder {
    /// The folder, relative to the repository.
    pub dir: String,
    /// Seconds of silence before the speech in each clip.
    pub speech_starts_at: f64,
}

/// One phrase of the bank.
#[derive(Clone, Debug, serde::Deserialize)]
pub struct Phrase {
    /// The rating it expresses, -2 ..= 2 (0 for advice).
    pub rating: i8,
    pub text: String,
    /// The action it advises, by environment id and the action's name in that
    /// environment ("left" is `push_left` in `mountain-car`); empty for a verdict.
    #[serde(default)]
    pub advice: BTreeMap<String, String>,
    /// Its recording (a file in the bank's clip folder), if it has one.
    #[serde(default)]
    pub clip: Option<String>,
    /// How long the recorded speech lasts, seconds (without the clip's padding).
    #[serde(default)]
    pub seconds: Option<f64>,
}

impl PhraseBank {
    /// The bank shipped with the crate.
    pub fn builtin() -> Self {
        Self::from_json(include_str!("../phrases.json")).expect("the shipped phrase bank parses")
    }

    /// Parses a bank; every rating -2 ..= 2 needs at least one phrase.
    pub fn from_json(text: &str) -> Result<Self, String> {
        #[derive(serde::Deserialize)]
        struct File {
            phrases: Vec<Phrase>,
            #[serde(default)]
            clips: Option<ClipFolder>,
        }
        let file: File = serde_json::from_str(text).map_err(|e| format!("phrase bank: {e}"))?;
        for rating in -2..=2 {
            if !file
                .phrases
                .iter()
                .any(|p| p.rating == rating && p.advice.is_empty())
            {
                return Err(format!("phrase bank has no phrase with rating {rating}"));
            }
        }
        Ok(Self {
            phrases: file.phrases,
            clips: file.clips,
        })
    }

    /// Where the bank's recordings are, if it has them.
    pub fn clips(&self) -> Option<&ClipFolder> {
        self.clips.as_ref()
    }

    /// Every phrase, in the bank's order.
    pub fn phrases(&self) -> &[Phrase] {
        &self.phrases
    }

    /// A random verdict meaning `rating`.
    pub fn pick<R: Rng + ?Sized>(&self, rating: i8, rng: &mut R) -> &Phrase {
        let matching: Vec<&Phrase> = (self.phrases.iter())
            .filter(|p| p.rating == rating && p.advice.is_empty())
            .collect();
        matching[rng.random_range(0..matching.len())]
    }

    /// A random phrase advising `action` in `env`, if the bank has one.
    pub fn pick_advice<R: Rng + ?Sized>(
        &self,
        env: &str,
        action: &str,
        rng: &mut R,
    ) -> Option<&Phrase> {
        let matching: Vec<&Phrase> = (self.phrases.iter())
            .filter(|p| p.advice.get(env).is_some_and(|a| a == action))
            .collect();
        (!matching.is_empty()).then(|| matching[rng.random_range(0..matching.len())])
    }

    /// The rating the bank gives a phrase, if it holds it.
    pub fn rating_of(&self, text: &str) -> Option<i8> {
        self.phrases
            .iter()
            .find(|p| p.text == text)
            .map(|p| p.rating)
    }
}

/// Scores a phrase with the rating the bank lists for it: a listener that understands
/// the teacher perfectly. The speech pipeline's sentiment model replaces it to measure
/// what imperfect understanding costs.
pub struct BankRatingScorer(pub PhraseBank);

impl SentimentScorer for BankRatingScorer {
    fn score(&mut self, text: &str) -> Result<f64, String> {
        self.0
            .rating_of(text)
            .map(f64::from)
            .ok_or_else(|| format!("'{text}' is not in the phrase bank"))
    }
}

/// A simulated person who speaks: the same decisions as [`SimulatedTeacher`], voiced as a
/// phrase of the bank for the rounded verdict. Its [`TeacherFeedback`] carries the phrase
/// and the rating it means; what the learner receives is whatever the speech path makes
/// of the phrase. A person cannot start a phrase while still saying the last one, nor
/// within `min_gap_seconds` of its end, which makes spoken feedback sparser.
pub struct VerbalTeacher {
    inner: SimulatedTeacher,
    bank: PhraseBank,
    seconds_per_word: f64,
    min_gap_seconds: f64,
    speaking_until: f64,
    advice: Option<AdviceActions>,
}

/// What a verbal teacher advises with: the environment and its actions' names, by index.
#[derive(Clone, Debug, PartialEq)]
pub struct AdviceActions {
    /// The environment's id, as the phrase bank's advice maps name it.
    pub env: String,
    /// The environment's action names, in its action order.
    pub actions: Vec<String>,
}

impl VerbalTeacher {
    /// A speaking teacher. A phrase lasts as long as its recording, or `seconds_per_word`
    /// per word (about 0.35 s) when it has none.
    pub fn new(
        inner: SimulatedTeacher,
        bank: PhraseBank,
        seconds_per_word: f64,
        min_gap_seconds: f64,
    ) -> Self {
        Self {
            inner,
            bank,
            seconds_per_word,
            min_gap_seconds,
            speaking_until: f64::NEG_INFINITY,
            advice: None,
        }
    }

    /// A teacher who also advises: on a share `advice_share` of the moments it reacts it
    /// says the oracle's best action as a phrase of the bank (a wrong action with the
    /// person's `wrong_advice_probability`). Every action needs a phrase in the bank.
    pub fn advising(mut self, actions: AdviceActions) -> Result<Self, String> {
        for action in &actions.actions {
            if (self.bank.phrases.iter()).all(|p| p.advice.get(&actions.env) != Some(action)) {
                return Err(format!(
                    "the phrase bank has no phrase advising {action} in {}",
                    actions.env
                ));
            }
        }
        self.advice = Some(actions);
        Ok(self)
    }

    /// The action the teacher advises in `observation`: the oracle's best, or, with the
    /// person's wrong-advice probability, one of the others at random.
    fn advised_action(&mut self, observation: &[f64], actions: usize) -> usize {
        let oracle = &self.inner.oracle;
        let best = (0..actions)
            .map(|a| (a, oracle.judge(observation, a)))
            .fold(
                (0, f64::NEG_INFINITY),
                |b, (a, v)| if v > b.1 { (a, v) } else { b },
            )
            .0;
        let rng = &mut self.inner.rng;
        if actions > 1 && rng.random::<f64>() < self.inner.person.wrong_advice_probability {
            let other = rng.random_range(0..actions - 1);
            if other >= best { other + 1 } else { other }
        } else {
            best
        }
    }

    /// The phrase really lasted until `end` (a recording's own length): the teacher
    /// waits for that instead of its own estimate.
    pub fn spoke_until(&mut self, end: f64) {
        self.speaking_until = end + self.min_gap_seconds;
    }
}

impl Teacher for VerbalTeacher {
    fn watch(
        &mut self,
        observation: &[f64],
        action: usize,
        time: f64,
    ) -> Result<Option<TeacherFeedback>, String> {
        if time < self.speaking_until {
            return Ok(None);
        }
        let Some(r) = self.inner.react(observation, action, time) else {
            return Ok(None);
        };
        if r.time < self.speaking_until {
            return Ok(None);
        }
        let advises = self.advice.is_some()
            && self.inner.rng.random::<f64>() < self.inner.person.advice_share;
        let (rating, advice, phrase) = if advises {
            let actions = self.advice.as_ref().expect("advises").actions.len();
            let action = self.advised_action(observation, actions);
            let advice = self.advice.as_ref().expect("advises");
            let phrase = (self.bank)
                .pick_advice(&advice.env, &advice.actions[action], &mut self.inner.rng)
                .expect("checked by VerbalTeacher::advising");
            (0, Some(action), phrase)
        } else {
            let rating = r.value.round().clamp(-2.0, 2.0) as i8;
            (rating, None, self.bank.pick(rating, &mut self.inner.rng))
        };
        let text = phrase.text.clone();
        let words = text.split_whitespace().count() as f64;
        let end = r.time + phrase.seconds.unwrap_or(words * self.seconds_per_word);
        self.spoke_until(end);
        Ok(Some(TeacherFeedback {
            event: FeedbackEvent {
                value: f64::from(rating),
                time: r.time,
            },
            oracle_value: r.oracle_value,
            utterance: Some(Utterance {
                text,
                onset: r.time,
                end,
            }),
            advice,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Says +1.5 for action 0 and -1.5 for action 1, whatever the state.
    struct Fixed;
    impl Oracle for Fixed {
        fn judge(&self, _: &[f64], action: usize) -> f64 {
            if action == 0 { 1.5 } else { -1.5 }
        }
    }

    fn count_feedback(person: PersonModel, action: usize) -> (usize, usize, f64) {
        let mut teacher = SimulatedTeacher::new(Arc::new(Fixed), person, 3).unwrap();
        let (mut given, mut wrong, mut delay) = (0, 0, 0.0);
        for i in 0..20_000 {
            let t = i as f64 * 0.1;
            if let Some(f) = teacher.watch(&[0.0], action, t).unwrap() {
                given += 1;
                wrong += usize::from(f.event.value.signum() != f.oracle_value.signum());
                delay += f.event.time - t;
                assert!((-2.0..=2.0).contains(&f.event.value));
            }
        }
        (given, wrong, delay / given as f64)
    }

    #[test]
    fn the_knobs_set_rate_delay_and_wrong_sign_share() {
        let (given, wrong, delay) = count_feedback(PersonModel::expert(), 0);
        // 20 000 steps at 0.3: 6000 +- 3 sd (about 195); wrong 5% of them; delay 0.25 s.
        assert!((5800..6200).contains(&given), "{given}");
        let share = wrong as f64 / given as f64;
        assert!((0.04..0.06).contains(&share), "{share}");
        assert!((delay - 0.25).abs() < 0.01, "{delay}");
        let (given, wrong, delay) = count_feedback(PersonModel::novice(), 1);
        assert!((2800..3200).contains(&given), "{given}");
        let share = wrong as f64 / given as f64;
        assert!((0.085..0.115).contains(&share), "{share}");
        assert!((delay - 0.6).abs() < 0.02, "{delay}");
    }

    #[test]
    fn the_verbal_teacher_speaks_phrases_of_its_verdict_and_waits_to_finish() {
        let bank = PhraseBank::builtin();
        let mut person = PersonModel::expert();
        person.feedback_probability = 1.0;
        person.wrong_sign_probability = 0.0;
        person.magnitude_noise_sd = 0.0;
        let inner = SimulatedTeacher::new(Arc::new(Fixed), person, 5).unwrap();
        let mut teacher = VerbalTeacher::new(inner, bank.clone(), 0.35, 0.5);
        let mut spoken = Vec::new();
        for i in 0..100 {
            if let Some(f) = teacher.watch(&[0.0], 1, i as f64 * 0.1).unwrap() {
                spoken.push(f);
            }
        }
        // -1.5 rounds to -2: every phrase is a "very negative" one of the bank.
        for f in &spoken {
            assert_eq!(f.event.value, -2.0);
            let text = &f.utterance.as_ref().unwrap().text;
            assert_eq!(bank.rating_of(text), Some(-2), "{text}");
        }
        // Phrases never overlap and keep the 0.5 s gap, so far fewer than 100 come out.
        assert!(spoken.len() < 40, "{}", spoken.len());
        for pair in spoken.windows(2) {
            let (a, b) = (
                pair[0].utterance.as_ref().unwrap(),
                pair[1].utterance.as_ref().unwrap(),
            );
            assert!(b.onset >= a.end + 0.5 - 1e-9);
        }
    }

    #[test]
    fn an_advising_teacher_advises_its_share_and_names_a_wrong_action_at_its_rate() {
        let mut person = PersonModel::expert();
        person.feedback_probability = 1.0;
        person.advice_share = 0.5;
        person.wrong_advice_probability = 0.2;
        let inner = SimulatedTeacher::new(Arc::new(Fixed), person, 11).unwrap();
        let actions = AdviceActions {
            env: "mountain-car".into(),
            actions: ["push_left", "no_push", "push_right"]
                .map(String::from)
                .to_vec(),
        };
        let bank = PhraseBank::builtin();
        let mut teacher = VerbalTeacher::new(inner, bank.clone(), 0.35, 0.0)
            .advising(actions)
            .unwrap();
        let (mut said, mut advised, mut wrong) = (0, 0, 0);
        for i in 0..40_000 {
            let Some(f) = teacher.watch(&[0.0], 1, i as f64 * 0.1).unwrap() else {
                continue;
            };
            said += 1;
            let text = &f.utterance.as_ref().unwrap().text;
            if let Some(action) = f.advice {
                advised += 1;
                // Fixed's best action is 0 (push_left) everywhere.
                wrong += usize::from(action != 0);
                let meant = &bank
                    .phrases()
                    .iter()
                    .find(|p| &p.text == text)
                    .unwrap()
                    .advice;
                let name = ["push_left", "no_push", "push_right"][action];
                assert_eq!(meant.get("mountain-car").map(String::as_str), Some(name));
            } else {
                let phrase = bank.phrases().iter().find(|p| &p.text == text).unwrap();
                assert!(phrase.advice.is_empty(), "{text}");
            }
        }
        // Half of about 6000 phrases advise (sd about 40); a fifth of those are wrong.
        let share = advised as f64 / said as f64;
        assert!((0.47..0.53).contains(&share), "{share} of {said}");
        let wrong_share = wrong as f64 / advised as f64;
        assert!(
            (0.17..0.23).contains(&wrong_share),
            "{wrong_share} of {advised}"
        );
    }

    #[test]
    fn an_advising_teacher_needs_a_phrase_for_every_action() {
        let inner = SimulatedTeacher::new(Arc::new(Fixed), PersonModel::expert(), 1).unwrap();
        let actions = AdviceActions {
            env: "mountain-car".into(),
            actions: vec!["push_left".into(), "jump".into()],
        };
        let err = VerbalTeacher::new(inner, PhraseBank::builtin(), 0.35, 0.0)
            .advising(actions)
            .err()
            .unwrap();
        assert!(
            err.contains("no phrase advising jump in mountain-car"),
            "{err}"
        );
    }

    #[test]
    fn a_bank_missing_a_rating_is_rejected() {
        let err =
            PhraseBank::from_json(r#"{"phrases": [{"rating": 2, "text": "great"}]}"#).unwrap_err();
        assert!(err.contains("rating -2"), "{err}");
    }
}
