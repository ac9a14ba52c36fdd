//! A simulated person in the participant's chair: the domain's oracle through a
//! [`PersonModel`], pressing the protocol's keys in a key condition and speaking phrases
//! of the [`PhraseBank`] in a spoken one.
//!
//! A key press is the protocol key nearest the person's verdict (same sign), pressed at
//! the reaction time, as the study receives it. A phrase goes through a [`SpeechSeam`]:
//! what the study's speech path would report about it and when. [`ModelledSpeech`] scores
//! the phrase's text with a sentiment scorer and reports it on the speech path's timing;
//! a recorded seam (in `tamer-study`) plays a real recording through the voice detector,
//! Whisper and the scorer.

use crate::chair::Occupant;
use crate::training_loop::{Micros, ShownStep, micros, seconds};
use crate::{BlockInput, TrainingError, UtteranceEvent};
use std::cmp::Ordering;
use std::collections::{BTreeMap, BinaryHeap};
use std::sync::Arc;
use tamer_env::EnvKind;
use tamer_teacher::{
    AdviceActions, Oracle, PersonModel, PhraseBank, SentimentScorer, SimulatedTeacher, Teacher,
    Utterance, VerbalTeacher,
};

/// What the speech path makes of a spoken phrase.
#[derive(Clone, Debug, PartialEq)]
pub struct Spoken {
    /// When the speaker really stopped (block time).
    pub end: Micros,
    /// What the session receives, and when (block time; event times in block seconds).
    pub inputs: Vec<(Micros, UtteranceEvent)>,
}

/// The study's speech path, seen from a simulated speaker.
pub trait SpeechSeam {
    /// What the session receives about `utterance`, a phrase meaning `rating` (times in
    /// block seconds).
    fn speak(&mut self, utterance: &Utterance, rating: i8) -> Result<Spoken, String>;
}

/// How long the speech path takes, from the acoustic events to the session.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SpeechTiming {
    /// From the acoustic onset to the voice detector reporting it.
    pub onset_report_seconds: f64,
    /// From the acoustic end to the detector closing the utterance.
    pub close_seconds: f64,
    /// From the acoustic end to the detector reporting the pause that transcription starts
    /// from; `None` when it starts at the close.
    pub pause_report_seconds: Option<f64>,
    /// Whisper and the sentiment model, begun at the pause (or the close).
    pub scoring_seconds: f64,
    /// From the acoustic end, the least silence after which the turn ends as soon as the
    /// transcript begun at the pause is ready (`tamer_audio::TurnTaker`; a phrase is a
    /// finished sentence); `None`: the score waits for the close.
    #[serde(default)]
    pub turn_end_seconds: Option<f64>,
}

impl SpeechTiming {
    /// From the acoustic end to the score: when the transcription begun at the pause
    /// finishes, at the turn's end or the close, whichever comes first (the wait makes sure
    /// the speech did not resume).
    pub fn score_seconds(&self) -> f64 {
        let wait =
            (self.turn_end_seconds).map_or(self.close_seconds, |t| t.min(self.close_seconds));
        match self.pause_report_seconds {
            Some(pause) => wait.max(pause + self.scoring_seconds),
            None => self.close_seconds + self.scoring_seconds,
        }
    }
}

/// A phrase scored from its text by a sentiment scorer (the real model, or the bank's
/// ratings), reported on [`SpeechTiming`]: onset reported after `onset_report_seconds`,
/// the score [`SpeechTiming::score_seconds`] after the end.
pub struct ModelledSpeech<S> {
    scorer: S,
    timing: SpeechTiming,
}

impl<S: SentimentScorer> ModelledSpeech<S> {
    /// A seam scoring with `scorer` on `timing`.
    pub fn new(scorer: S, timing: SpeechTiming) -> Self {
        Self { scorer, timing }
    }
}

impl<S: SentimentScorer> SpeechSeam for ModelledSpeech<S> {
    fn speak(&mut self, utterance: &Utterance, _rating: i8) -> Result<Spoken, String> {
        let (onset, end) = (micros(utterance.onset), micros(utterance.end));
        let score = self
            .scorer
            .score(&utterance.text)
            .map_err(|e| format!("scoring \"{}\": {e}", utterance.text))?;
        let t = self.timing;
        Ok(Spoken {
            end,
            inputs: vec![
                (
                    onset + micros(t.onset_report_seconds),
                    UtteranceEvent::SpeechStarted {
                        onset: seconds(onset),
                    },
                ),
                (
                    end + micros(t.score_seconds()),
                    UtteranceEvent::Scored {
                        transcript: utterance.text.clone(),
                        score,
                        onset: seconds(onset),
                        end: seconds(end),
                    },
                ),
            ],
        })
    }
}

/// How a simulated person speaks.
#[derive(Clone, Debug)]
pub struct Voice {
    /// The phrases they say.
    pub bank: PhraseBank,
    /// Seconds per spoken word.
    pub seconds_per_word: f64,
    /// Quiet seconds after a phrase before the next.
    pub min_gap_seconds: f64,
    /// The actions they advise, in a condition that takes advice (see
    /// [`VerbalTeacher::advising`]); `None`: they only judge.
    pub advice: Option<AdviceActions>,
}

impl Voice {
    /// This voice advising `env`'s actions as well as judging.
    pub fn advising(mut self, env: EnvKind) -> Self {
        let actions = tamer_env::make_env(env)
            .spec()
            .actions
            .iter()
            .map(|a| a.name.to_owned())
            .collect();
        self.advice = Some(AdviceActions {
            env: env.id().to_owned(),
            actions,
        });
        self
    }
}

enum Person {
    Keys(SimulatedTeacher),
    Voice(VerbalTeacher),
}

/// One input a simulated person decided on.
pub type Reaction = (Micros, BlockInput);

/// A simulated participant: see the module doc.
pub struct SimulatedParticipant {
    person: Person,
    keys: Vec<(String, f64)>,
}

impl SimulatedParticipant {
    /// A person with its own seeded randomness, pressing `keys` or, with a `voice`,
    /// speaking.
    pub fn new(
        oracle: Arc<dyn Oracle>,
        person: PersonModel,
        seed: u64,
        keys: &BTreeMap<String, f64>,
        voice: Option<Voice>,
    ) -> Result<Self, String> {
        let teacher = SimulatedTeacher::new(oracle, person, seed)?;
        Ok(Self {
            person: match voice {
                None => Person::Keys(teacher),
                Some(v) => {
                    let verbal =
                        VerbalTeacher::new(teacher, v.bank, v.seconds_per_word, v.min_gap_seconds);
                    Person::Voice(match v.advice {
                        Some(actions) => verbal.advising(actions)?,
                        None => verbal,
                    })
                }
            },
            keys: keys.iter().map(|(k, v)| (k.clone(), *v)).collect(),
        })
    }

    /// Watches `shown` and returns the inputs the person decides on; a phrase goes
    /// through `seam`.
    pub fn react(
        &mut self,
        shown: &[ShownStep],
        seam: &mut dyn SpeechSeam,
    ) -> Result<Vec<Reaction>, String> {
        let mut out = Vec::new();
        for step in shown {
            let t = seconds(step.time);
            match &mut self.person {
                Person::Keys(teacher) => {
                    let Some(f) = teacher.watch(&step.observation, step.action, t)? else {
                        continue;
                    };
                    if let Some(key) = nearest_key(&self.keys, f.event.value) {
                        out.push((micros(f.event.time).max(step.time), BlockInput::Key(key)));
                    }
                }
                Person::Voice(teacher) => {
                    let Some(f) = teacher.watch(&step.observation, step.action, t)? else {
                        continue;
                    };
                    let utterance = f.utterance.expect("a verbal teacher speaks");
                    let spoken = seam.speak(&utterance, f.event.value as i8)?;
                    teacher.spoke_until(seconds(spoken.end));
                    out.extend(
                        spoken
                            .inputs
                            .into_iter()
                            .map(|(at, e)| (at.max(step.time), BlockInput::Utterance(e))),
                    );
                }
            }
        }
        Ok(out)
    }
}

/// The protocol key whose value is nearest `value`, of the same sign.
pub fn nearest_key(keys: &[(String, f64)], value: f64) -> Option<String> {
    keys.iter()
        .filter(|(_, v)| v.signum() == value.signum())
        .min_by(|a, b| (a.1 - value).abs().total_cmp(&(b.1 - value).abs()))
        .map(|(k, _)| k.clone())
}

/// Things planned for later, earliest first, ties in the order planned.
pub struct Planned<T = BlockInput> {
    heap: BinaryHeap<PlannedItem<T>>,
    order: u64,
}

struct PlannedItem<T> {
    at: Micros,
    order: u64,
    item: T,
}

impl<T> PartialEq for PlannedItem<T> {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl<T> Eq for PlannedItem<T> {}
impl<T> PartialOrd for PlannedItem<T> {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl<T> Ord for PlannedItem<T> {
    /// Earliest first in a max-heap; ties in insertion order.
    fn cmp(&self, other: &Self) -> Ordering {
        other.at.cmp(&self.at).then(other.order.cmp(&self.order))
    }
}

impl<T> Default for Planned<T> {
    fn default() -> Self {
        Self {
            heap: BinaryHeap::new(),
            order: 0,
        }
    }
}

impl<T> Planned<T> {
    /// Plans `item` at `at`.
    pub fn push(&mut self, at: Micros, item: T) {
        self.order += 1;
        self.heap.push(PlannedItem {
            at,
            order: self.order,
            item,
        });
    }

    /// When the next item is due.
    pub fn next_at(&self) -> Option<Micros> {
        self.heap.peek().map(|p| p.at)
    }

    /// The next item due at or before `at`, with its time.
    pub fn pop_due(&mut self, at: Micros) -> Option<(Micros, T)> {
        if self.heap.peek().is_some_and(|p| p.at <= at) {
            self.heap.pop().map(|p| (p.at, p.item))
        } else {
            None
        }
    }
}

/// A simulated participant with their own speech seam: the simulator's occupant.
pub struct SimulatedOccupant {
    participant: SimulatedParticipant,
    seam: Box<dyn SpeechSeam + Send>,
    planned: Planned,
}

impl SimulatedOccupant {
    /// `participant` speaking through `seam`.
    pub fn new(participant: SimulatedParticipant, seam: Box<dyn SpeechSeam + Send>) -> Self {
        Self {
            participant,
            seam,
            planned: Planned::default(),
        }
    }
}

impl Occupant for SimulatedOccupant {
    type Error = TrainingError;

    fn next_at(&self) -> Option<Micros> {
        self.planned.next_at()
    }

    fn watch(&mut self, shown: &[ShownStep]) -> Result<(), TrainingError> {
        for (at, input) in self
            .participant
            .react(shown, self.seam.as_mut())
            .map_err(TrainingError::Teacher)?
        {
            self.planned.push(at, input);
        }
        Ok(())
    }

    fn pop_due(&mut self, at: Micros) -> Result<Option<BlockInput>, TrainingError> {
        Ok(self.planned.pop_due(at).map(|(_, input)| input))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_advice_phrase_of_the_bank_is_read_as_the_action_it_means() {
        let bank = PhraseBank::builtin();
        let mut checked = 0;
        for env in EnvKind::ALL {
            let vocabulary = tamer_advice::AdviceVocabulary::builtin(env);
            for phrase in bank.phrases() {
                if let Some(action) = phrase.advice.get(env.id()) {
                    let heard = vocabulary.parse(&phrase.text).expect("advice");
                    assert_eq!(
                        vocabulary.action_name(heard.action),
                        action,
                        "{}",
                        phrase.text
                    );
                    assert!(!heard.judges, "{}", phrase.text);
                    checked += 1;
                }
            }
        }
        // Three actions of the car and seven of the arm, each with a phrase or more.
        assert!(checked >= 10, "{checked}");
    }

    #[test]
    fn the_nearest_key_of_the_verdicts_sign_is_pressed() {
        let keys = vec![
            ("ArrowDown".to_string(), -1.0),
            ("ArrowUp".to_string(), 1.0),
            ("PageDown".to_string(), -2.0),
            ("PageUp".to_string(), 2.0),
        ];
        assert_eq!(nearest_key(&keys, 1.4).as_deref(), Some("ArrowUp"));
        assert_eq!(nearest_key(&keys, 1.6).as_deref(), Some("PageUp"));
        assert_eq!(nearest_key(&keys, -0.2).as_deref(), Some("ArrowDown"));
        assert_eq!(nearest_key(&keys, -1.9).as_deref(), Some("PageDown"));
        assert_eq!(nearest_key(&keys[1..2], -1.0), None);
    }

    #[test]
    fn modelled_speech_reports_the_onset_and_then_the_score_on_its_timing() {
        struct Half;
        impl SentimentScorer for Half {
            fn score(&mut self, text: &str) -> Result<f64, String> {
                Ok(text.len() as f64 / 2.0)
            }
        }
        let timing = SpeechTiming {
            onset_report_seconds: 0.1,
            close_seconds: 0.24,
            pause_report_seconds: None,
            scoring_seconds: 0.3,
            turn_end_seconds: Some(0.3),
        };
        let mut seam = ModelledSpeech::new(Half, timing);
        let spoken = seam
            .speak(
                &Utterance {
                    text: "good".into(),
                    onset: 2.0,
                    end: 2.7,
                },
                1,
            )
            .unwrap();
        assert_eq!(spoken.end, 2_700_000);
        // Onset reported at 2.0 + 0.1; the score ("good": 4 / 2) at 2.7 + 0.24 + 0.3.
        assert_eq!(
            spoken.inputs,
            vec![
                (2_100_000, UtteranceEvent::SpeechStarted { onset: 2.0 }),
                (
                    3_240_000,
                    UtteranceEvent::Scored {
                        transcript: "good".into(),
                        score: 2.0,
                        onset: 2.0,
                        end: 2.7
                    }
                ),
            ]
        );
    }

    /// Scoring begun at the pause hides behind the close when it is quicker than the
    /// hangover, and shows past it when slower; without a pause it follows the close. A turn
    /// that ends at the pause does not wait for the close.
    #[test]
    fn the_score_comes_at_the_close_or_when_scoring_begun_at_the_pause_ends() {
        let timing = |pause, scoring_seconds, turn_end_seconds| SpeechTiming {
            onset_report_seconds: 0.1,
            close_seconds: 0.5,
            pause_report_seconds: pause,
            scoring_seconds,
            turn_end_seconds,
        };
        assert!((timing(None, 0.3, None).score_seconds() - 0.8).abs() < 1e-12);
        assert!((timing(Some(0.02), 0.3, None).score_seconds() - 0.5).abs() < 1e-12);
        assert!((timing(Some(0.02), 0.6, None).score_seconds() - 0.62).abs() < 1e-12);
        // A turn ending after 0.3 s of silence: at 0.3 s, or when the scoring ends.
        assert!((timing(Some(0.1), 0.1, Some(0.3)).score_seconds() - 0.3).abs() < 1e-12);
        assert!((timing(Some(0.1), 0.3, Some(0.3)).score_seconds() - 0.4).abs() < 1e-12);
        assert!((timing(Some(0.1), 0.6, Some(0.3)).score_seconds() - 0.7).abs() < 1e-12);
    }
}
