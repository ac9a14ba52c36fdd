//! Headless sessions: a whole session driven by a script on a virtual clock, no window.
//!
//! The script stands in for the participant: it consents, fills in the forms, presses keys
//! and speaks at given moments (WAV files run through the real capture pipeline, i.e. the
//! voice activity detector or push-to-talk of `tamer-audio`, then Whisper and the sentiment
//! model of `tamer-speech`), and the experimenter's commands. A simulated teacher
//! (`tamer-teacher`: the domain's oracle through a person preset) can stand in for the key
//! presses, and, given clips, speak too. The engine decides everything else exactly as in a
//! live session; only the clock is virtual.
//!
//! # Script schema (JSON; unknown fields are refused and errors name the field)
//! ```json
//! {
//!   "consent": true,                  // the welcome screen's answer (default true)
//!   "screen_seconds": 1.0,            // virtual seconds on each text screen and form
//!   "scoring_seconds": 0.2,           // virtual transcription + scoring latency
//!   "reuse_transcripts": true,        // run the models once per distinct utterance
//!   "answers": {"sus": {"sus1": 4, "...": 2}},          // instrument id -> form
//!   "answers_after": {"nlp": {"sus": {"sus1": 5}}},     // condition -> instrument -> form
//!                                     // (merged over `answers` after that condition)
//!   "blocks": {                       // condition id, "practice", or "default"
//!     "nlp-pauses": {
//!       "events": [{"at": 2.0, "wav": "../../assets/audio/good_job.wav"},
//!                  {"at": 3.5, "key": "ArrowUp"},
//!                  {"at": 9.0, "experimenter": "pause"}],   // pause | resume | skip | abort
//!       "repeat_every": 12.0,         // replay the events every 12 s until the block ends
//!       "teacher": {"person": "expert", "seed": 1,  // expert | novice | {knobs}
//!                   "clips": {"positive": ["..wav"], "negative": ["..wav"]},
//!                   "scorer": "model",                       // | "bank" (without clips)
//!                   "seconds_per_word": 0.35,
//!                   "min_gap_seconds": 3.0}
//!     }
//!   }
//! }
//! ```
//! Event times are seconds after the block's training starts (after a resume: after it
//! continues). WAV paths are relative to the script file. The teacher is `tamer-training`'s
//! simulated participant, the same as `tamer-lab simulate`'s: in key conditions it presses
//! the protocol key whose value is nearest its verdict; in spoken conditions it says a
//! phrase of the bank for its verdict, never while still speaking nor within
//! `min_gap_seconds` after. With `clips` it plays a clip of the verdict's sign through the
//! voice detector, Whisper and the sentiment model; without, the phrase's text is scored
//! by the sentiment model (`"scorer": "model"`) or the bank's own rating (`"bank"`) and
//! reported on the detector's timing, with `scoring_seconds` counted from the pause that
//! ends the speech (see [`modelled_speech_timing`]).
//!
//! Loading refuses what would fail, hang or silently never happen later: a `pause` with no
//! later `resume`, `skip` or `abort` in its block, a block's events out of time order, an
//! event at or past `repeat_every` or past the end of a block that `training.minutes`
//! bounds, answers for a form or condition the protocol does not have, and (unless consent
//! is declined) a form's answers missing or out of its scale.

use crate::StudyError;
use crate::clock::{Clock, VirtualClock};
use crate::recorded::{Heard, HeardCache, HeardText, capture, samples_key, utterance_event};
use crate::recordings::Recording;
use crate::session::Block;
use crate::session::{ExperimenterCommand, Input, Screen, Session, UtteranceEvent, step};
use serde::Deserialize;
use std::cell::Cell;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use tamer_audio::{Audio16k, SegmentMode, Utterance, VadConfig};
use tamer_learner::Condition;
use tamer_questionnaires::Answers;
use tamer_speech::{SpeechError, SpeechPipeline};
use tamer_teacher::{
    BankRatingScorer, Oracle, PersonSpec, PhraseBank, SentimentScorer,
    Utterance as TeacherUtterance,
};
use tamer_training::participant::{Planned, Voice};
use tamer_training::seeds::RunSeeds;
use tamer_training::{
    BlockInput, Chair, Micros, ModelledSpeech, Occupant, ShownStep, SimulatedParticipant,
    SpeechSeam, SpeechTiming, Spoken, TrainingError, micros, seconds, sit,
};

/// A parsed, checked headless script.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Script {
    /// The consent decision on the welcome screen.
    #[serde(default = "yes")]
    pub consent: bool,
    /// Virtual seconds spent on each text screen and form.
    #[serde(default = "one")]
    pub screen_seconds: f64,
    /// Virtual seconds from the end of an utterance being detected to its score arriving
    /// (what Whisper and the scorer take live; a fixed number keeps logs reproducible).
    #[serde(default = "scoring")]
    pub scoring_seconds: f64,
    /// Transcribe and score each distinct utterance once and reuse the result when the same
    /// recording comes again (the detector cuts it to the same samples, and greedy Whisper
    /// and the scorer are deterministic, so the result is the same; it saves seconds of CPU
    /// per repeat). `false` runs the models on every utterance.
    #[serde(default = "yes")]
    pub reuse_transcripts: bool,
    /// Forms by instrument id.
    #[serde(default)]
    pub answers: BTreeMap<String, Answers>,
    /// Per condition id, forms whose items replace those of `answers` after that condition.
    #[serde(default)]
    pub answers_after: BTreeMap<String, BTreeMap<String, Answers>>,
    /// Per block (a condition id, `practice`, or `default` for the rest).
    #[serde(default)]
    pub blocks: BTreeMap<String, BlockScript>,
    /// The script file (set by the loader).
    #[serde(skip)]
    pub source: PathBuf,
    /// Every WAV the script names, loaded once.
    #[serde(skip)]
    audio: HashMap<PathBuf, Audio16k>,
    /// Whether a teacher scores phrases with the sentiment model.
    #[serde(skip)]
    needs_models: bool,
}

fn yes() -> bool {
    true
}
fn one() -> f64 {
    1.0
}
fn scoring() -> f64 {
    0.3
}

/// What happens during one training block.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockScript {
    /// Timed inputs, seconds after the block starts.
    #[serde(default)]
    pub events: Vec<ScriptEvent>,
    /// Replays `events` with this period until the block ends.
    #[serde(default)]
    pub repeat_every: Option<f64>,
    /// A simulated teacher watching every step.
    #[serde(default)]
    pub teacher: Option<TeacherScript>,
}

/// One timed input: exactly one of `key`, `wav` and `experimenter`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScriptEvent {
    /// Seconds after the block starts.
    pub at: f64,
    /// A key press, by the protocol's key name.
    #[serde(default)]
    pub key: Option<String>,
    /// A recording the participant speaks (relative to the script file).
    #[serde(default)]
    pub wav: Option<PathBuf>,
    /// An experimenter command.
    #[serde(default)]
    pub experimenter: Option<ExperimenterName>,
}

/// Experimenter commands by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExperimenterName {
    /// [`ExperimenterCommand::Pause`].
    Pause,
    /// [`ExperimenterCommand::Resume`].
    Resume,
    /// [`ExperimenterCommand::SkipToQuestionnaire`].
    Skip,
    /// [`ExperimenterCommand::Abort`].
    Abort,
}

impl ExperimenterName {
    fn command(self) -> ExperimenterCommand {
        match self {
            ExperimenterName::Pause => ExperimenterCommand::Pause,
            ExperimenterName::Resume => ExperimenterCommand::Resume,
            ExperimenterName::Skip => ExperimenterCommand::SkipToQuestionnaire,
            ExperimenterName::Abort => ExperimenterCommand::Abort,
        }
    }
}

/// A simulated teacher for a block.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeacherScript {
    /// The person: a preset's name, `expert` or `novice`, or its knobs (tamer-teacher's
    /// [`tamer_teacher::PersonModel`]), as a pilot gives each participant their own.
    pub person: PersonSpec,
    /// Mixed with the participant number and stage so every block reacts differently.
    #[serde(default)]
    pub seed: u64,
    /// Recordings to speak in spoken conditions, by the verdict's sign.
    #[serde(default)]
    pub clips: Option<Clips>,
    /// Quiet seconds after a phrase before the teacher speaks again.
    #[serde(default = "gap")]
    pub min_gap_seconds: f64,
    /// How phrases are scored without `clips`.
    #[serde(default)]
    pub scorer: TeacherScorer,
    /// Seconds per spoken word, for phrases without a recording.
    #[serde(default = "word")]
    pub seconds_per_word: f64,
}

/// How a teacher's phrases are scored when it has no clips.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TeacherScorer {
    /// The installed sentiment model, as the study scores speech.
    #[default]
    Model,
    /// The rating the phrase bank gives it (a listener that understands perfectly).
    Bank,
}

fn word() -> f64 {
    0.35
}

fn gap() -> f64 {
    3.0
}

/// Recordings for a speaking teacher.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Clips {
    /// Praise, played in turn.
    pub positive: Vec<PathBuf>,
    /// Criticism, played in turn.
    pub negative: Vec<PathBuf>,
}

/// What can go wrong with a script or while running it.
#[derive(Debug, thiserror::Error)]
pub enum ScriptError {
    /// The file could not be read.
    #[error("{}", path.display())]
    Io {
        /// The script file.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// Not valid JSON, an unknown field or a value of the wrong type.
    #[error(
        "{file}: field `{field}`: {message}; fix the script (the schema is in crates/tamer-study/src/headless.rs)"
    )]
    Parse {
        /// The script file.
        file: String,
        /// The field path.
        field: String,
        /// The parser's message.
        message: String,
    },
    /// A value out of range, or a name the protocol does not know.
    #[error("{file}: field `{field}`: {problem}")]
    Invalid {
        /// The script file.
        file: String,
        /// The field path.
        field: String,
        /// What is wrong and what is allowed.
        problem: String,
    },
    /// A WAV file the script names is missing or unreadable.
    #[error("{file}: field `{field}`")]
    Wav {
        /// The script file.
        file: String,
        /// The field path.
        field: String,
        /// The audio crate's error (it names the WAV file).
        source: tamer_audio::AudioError,
    },
    /// The session reached a form the script has no answers for.
    #[error(
        "{file}: field `answers.{instrument}`: the session asks for the `{instrument}` form{after}, and the script has no answers for it"
    )]
    MissingAnswers {
        /// The script file.
        file: String,
        /// The instrument id.
        instrument: String,
        /// " after <condition>" for post-condition forms.
        after: String,
    },
    /// The session refused the script's answers.
    #[error("{file}: field `answers.{instrument}`: the form was refused: {problems}")]
    AnswersRejected {
        /// The script file.
        file: String,
        /// The instrument id.
        instrument: String,
        /// What the questionnaire said.
        problems: String,
    },
    /// The script plays speech but no speech pipeline was given.
    #[error(
        "{file}: the script plays recorded speech, which needs the Whisper and sentiment models: {}",
        tamer_models::INSTALL_HINT
    )]
    NoSpeech {
        /// The script file.
        file: String,
    },
    /// Transcription or scoring failed (other than a runaway decode, which is logged).
    #[error(transparent)]
    Speech(#[from] SpeechError),
    /// The session refused a request.
    #[error(transparent)]
    Study(Box<StudyError>),
}

impl From<StudyError> for ScriptError {
    fn from(e: StudyError) -> Self {
        ScriptError::Study(Box::new(e))
    }
}

impl From<TrainingError> for ScriptError {
    fn from(e: TrainingError) -> Self {
        StudyError::from(e).into()
    }
}

impl Script {
    /// Reads, parses and checks a script against the protocol it will drive: key names,
    /// block names, WAV files (each is loaded now, so a missing one fails before the
    /// session starts) and numbers.
    pub fn load(path: impl AsRef<Path>, protocol: &crate::Protocol) -> Result<Self, ScriptError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ScriptError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_json(&text, path, protocol)
    }

    /// [`Script::load`] for text; `source` names the file and anchors relative WAV paths.
    pub fn from_json(
        text: &str,
        source: &Path,
        protocol: &crate::Protocol,
    ) -> Result<Self, ScriptError> {
        let file = source.display().to_string();
        let de = &mut serde_json::Deserializer::from_str(text);
        let mut script: Script =
            serde_path_to_error::deserialize(de).map_err(|e| ScriptError::Parse {
                file: file.clone(),
                field: e.path().to_string(),
                message: e.inner().to_string(),
            })?;
        script.source = source.to_owned();
        let invalid = |field: String, problem: String| ScriptError::Invalid {
            file: file.clone(),
            field,
            problem,
        };
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if !(script.screen_seconds.is_finite() && script.screen_seconds >= 0.0) {
            return Err(invalid("screen_seconds".into(), "seconds >= 0".into()));
        }
        if !(script.scoring_seconds.is_finite() && script.scoring_seconds >= 0.0) {
            return Err(invalid("scoring_seconds".into(), "seconds >= 0".into()));
        }
        let blocks: Vec<String> = ["practice", "default"]
            .into_iter()
            .map(str::to_owned)
            .chain(
                protocol
                    .conditions
                    .iter()
                    .map(|c| c.condition.id().to_owned()),
            )
            .collect();
        for name in script.answers_after.keys() {
            if name.parse::<Condition>().is_err() {
                return Err(invalid(
                    format!("answers_after.{name}"),
                    format!(
                        "a condition id: {}",
                        Condition::ALL.map(Condition::id).join(", ")
                    ),
                ));
            }
        }
        let keys: Vec<&str> = protocol.keys.keys().map(String::as_str).collect();
        let mut wavs: Vec<(String, PathBuf)> = Vec::new();
        let mut needs_models = false;
        for (name, block) in &script.blocks {
            let at = format!("blocks.{name}");
            if !blocks.contains(name) {
                return Err(invalid(
                    at,
                    format!(
                        "a block of this protocol ({}): {}",
                        protocol.source.display(),
                        blocks.join(", ")
                    ),
                ));
            }
            if let Some(r) = block.repeat_every
                && !positive(r)
            {
                return Err(invalid(format!("{at}.repeat_every"), "seconds > 0".into()));
            }
            let ends_at = block_end_seconds(protocol, name, block);
            let mut previous = 0.0;
            for (i, e) in block.events.iter().enumerate() {
                let at = format!("{at}.events[{i}]");
                if !(e.at.is_finite() && e.at >= 0.0) {
                    return Err(invalid(format!("{at}.at"), "seconds >= 0".into()));
                }
                if e.at < previous {
                    return Err(invalid(
                        format!("{at}.at"),
                        format!(
                            "events in time order: {} s comes after an event at {previous} s",
                            e.at
                        ),
                    ));
                }
                previous = e.at;
                if let Some(period) = block.repeat_every
                    && e.at >= period
                {
                    return Err(invalid(
                        format!("{at}.at"),
                        format!("a time before repeat_every ({period} s), or it never happens"),
                    ));
                }
                if let Some(end) = ends_at
                    && e.at >= end
                {
                    return Err(invalid(
                        format!("{at}.at"),
                        format!(
                            "a time before the block ends: its training lasts {end} s \
                             (training.minutes of {}), so the event never happens",
                            protocol.source.display()
                        ),
                    ));
                }
                let given = [e.key.is_some(), e.wav.is_some(), e.experimenter.is_some()];
                if given.iter().filter(|&&g| g).count() != 1 {
                    return Err(invalid(
                        at,
                        "exactly one of `key`, `wav` and `experimenter`".into(),
                    ));
                }
                if let Some(key) = &e.key
                    && !protocol.keys.contains_key(key)
                {
                    return Err(invalid(
                        format!("{at}.key"),
                        format!("a key of the protocol: {}", keys.join(", ")),
                    ));
                }
                if let Some(wav) = &e.wav {
                    wavs.push((format!("{at}.wav"), wav.clone()));
                }
            }
            if let Some(i) = unresumed_pause(block) {
                return Err(invalid(
                    format!("{at}.events[{i}].experimenter"),
                    "a `pause` needs a later `resume` (or `skip` or `abort`) in the same block, \
                     or the block never ends"
                        .into(),
                ));
            }
            if let Some(t) = &block.teacher {
                let at = format!("{at}.teacher");
                t.person
                    .model()
                    .map_err(|e| invalid(format!("{at}.person"), e))?;
                if !(t.min_gap_seconds.is_finite() && t.min_gap_seconds >= 0.0) {
                    return Err(invalid(
                        format!("{at}.min_gap_seconds"),
                        "seconds >= 0".into(),
                    ));
                }
                if !positive(t.seconds_per_word) {
                    return Err(invalid(
                        format!("{at}.seconds_per_word"),
                        "seconds > 0".into(),
                    ));
                }
                let spoken = protocol.conditions.iter().any(|c| c.condition.spoken());
                needs_models |= spoken && t.clips.is_none() && t.scorer == TeacherScorer::Model;
                if let Some(clips) = &t.clips {
                    for (sign, list) in
                        [("positive", &clips.positive), ("negative", &clips.negative)]
                    {
                        if list.is_empty() {
                            return Err(invalid(
                                format!("{at}.clips.{sign}"),
                                "at least one WAV file".into(),
                            ));
                        }
                        for (i, wav) in list.iter().enumerate() {
                            wavs.push((format!("{at}.clips.{sign}[{i}]"), wav.clone()));
                        }
                    }
                }
            }
        }
        script.needs_models = needs_models;
        script.check_answers(protocol)?;
        let base = source.parent().unwrap_or(Path::new(".")).to_owned();
        for (field, wav) in wavs {
            let full = base.join(&wav);
            if script.audio.contains_key(&full) {
                continue;
            }
            let audio = tamer_audio::load_wav(&full).map_err(|source| ScriptError::Wav {
                file: file.clone(),
                field,
                source,
            })?;
            script.audio.insert(full, audio);
        }
        Ok(script)
    }

    /// Checks the answers against the forms the protocol shows, so that a missing or
    /// out-of-range answer fails before the session starts rather than hours into it.
    /// A script that declines consent reaches no form and needs no answers.
    fn check_answers(&self, protocol: &crate::Protocol) -> Result<(), ScriptError> {
        let file = self.source.display().to_string();
        let invalid = |field: String, problem: String| ScriptError::Invalid {
            file: file.clone(),
            field,
            problem,
        };
        let q = &protocol.questionnaires;
        let once: Vec<&String> = q.pre.iter().chain(&q.post_study).collect();
        let shown: Vec<&str> = once
            .iter()
            .copied()
            .chain(&q.post_condition)
            .map(String::as_str)
            .collect();
        for id in self.answers.keys() {
            if !shown.contains(&id.as_str()) {
                return Err(invalid(
                    format!("answers.{id}"),
                    format!("a form this protocol shows: {}", shown.join(", ")),
                ));
            }
        }
        let conditions: Vec<&str> = protocol
            .conditions
            .iter()
            .map(|c| c.condition.id())
            .collect();
        for (condition, forms) in &self.answers_after {
            if !conditions.contains(&condition.as_str()) {
                return Err(invalid(
                    format!("answers_after.{condition}"),
                    format!("a condition of this protocol: {}", conditions.join(", ")),
                ));
            }
            for id in forms.keys() {
                if !q.post_condition.contains(id) {
                    return Err(invalid(
                        format!("answers_after.{condition}.{id}"),
                        format!(
                            "a form shown after each condition: {}",
                            q.post_condition.join(", ")
                        ),
                    ));
                }
            }
        }
        if !self.consent {
            return Ok(());
        }
        let mut forms: Vec<(&String, Option<Condition>)> =
            once.iter().map(|&id| (id, None)).collect();
        for spec in &protocol.conditions {
            forms.extend(q.post_condition.iter().map(|id| (id, Some(spec.condition))));
        }
        for (id, condition) in forms {
            let instrument = protocol.instrument(id)?;
            let answers =
                self.answers(id, condition)
                    .ok_or_else(|| ScriptError::MissingAnswers {
                        file: file.clone(),
                        instrument: id.clone(),
                        after: condition.map(|c| format!(" after {c}")).unwrap_or_default(),
                    })?;
            if let Err(e) = instrument.validate_answers(&answers) {
                return Err(ScriptError::AnswersRejected {
                    file: file.clone(),
                    instrument: id.clone(),
                    problems: match condition {
                        Some(c) => format!("after {c}: {e}"),
                        None => e.to_string(),
                    },
                });
            }
        }
        Ok(())
    }

    /// Whether running this script needs the speech models: it plays recordings, or a
    /// teacher's phrases are scored by the sentiment model.
    pub fn needs_speech(&self) -> bool {
        !self.audio.is_empty() || self.needs_models
    }

    fn block(&self, block: Block) -> Option<&BlockScript> {
        let name = match block {
            Block::Practice(_) => "practice".to_owned(),
            Block::Condition(c) => c.id().to_owned(),
        };
        self.blocks
            .get(&name)
            .or_else(|| self.blocks.get("default"))
    }

    fn wav(&self, path: &Path) -> &Audio16k {
        let full = self.source.parent().unwrap_or(Path::new(".")).join(path);
        &self.audio[&full]
    }

    fn answers(&self, instrument: &str, condition: Option<Condition>) -> Option<Answers> {
        let base = self.answers.get(instrument);
        let over = condition
            .and_then(|c| self.answers_after.get(c.id()))
            .and_then(|m| m.get(instrument));
        match (base, over) {
            (None, None) => None,
            (Some(b), None) => Some(b.clone()),
            (None, Some(o)) => Some(o.clone()),
            (Some(b), Some(o)) => {
                let mut merged = b.clone();
                for (item, response) in o.iter() {
                    merged.set(item, response.clone());
                }
                Some(merged)
            }
        }
    }
}

/// The seconds after which a block's training has surely ended, for the events that come
/// too late: a condition's `training.minutes`, in a block without experimenter pauses (a
/// pause stops the training clock but not the script's). None where only episodes bound it.
fn block_end_seconds(protocol: &crate::Protocol, name: &str, block: &BlockScript) -> Option<f64> {
    let paused = block
        .events
        .iter()
        .any(|e| e.experimenter == Some(ExperimenterName::Pause));
    if name == "practice" || paused {
        return None;
    }
    protocol.training.minutes.map(|m| m * 60.0)
}

/// The index of a `pause` event that no later `resume`, `skip` or `abort` of the block
/// ends: the block would then halt for good and the virtual clock spin on. Events run in
/// time order, ties in file order; with `repeat_every`, any `resume` comes round again.
fn unresumed_pause(block: &BlockScript) -> Option<usize> {
    let mut commands: Vec<(f64, usize, ExperimenterName)> = block
        .events
        .iter()
        .enumerate()
        .filter_map(|(i, e)| e.experimenter.map(|c| (e.at, i, c)))
        .collect();
    if block.repeat_every.is_some() && commands.iter().any(|c| c.2 == ExperimenterName::Resume) {
        return None;
    }
    commands.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut open = None;
    for (_, i, command) in commands {
        match command {
            ExperimenterName::Pause => open = open.or(Some(i)),
            ExperimenterName::Resume => open = None,
            ExperimenterName::Skip | ExperimenterName::Abort => return None,
        }
    }
    open
}

/// What a headless run did, for the command's summary.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunSummary {
    /// Utterances transcribed and scored: (transcript, score).
    pub utterances: Vec<(String, f64)>,
    /// Utterances that gave no feedback (no words, or a runaway decode).
    pub discarded: usize,
    /// Utterances the models ran on (the others reused an identical utterance's result).
    pub transcribed: usize,
    /// Key presses made by the script or the simulated teacher.
    pub keys: usize,
    /// Virtual seconds the run took.
    pub seconds: f64,
}

/// Something due at a block time.
enum Due {
    /// The script's event `i`.
    Script(usize),
    /// An input for the session.
    Input(BlockInput),
    /// A recording starts playing.
    Wav(PathBuf),
    /// The voice detector closed an utterance: transcribe and score it, unless the speech
    /// path already did at the pause it closed at.
    Score(Utterance, Option<HeardText>),
    /// The speech pipeline's report on an utterance, with its recording.
    Heard(UtteranceEvent, Recording),
}

/// Starts `participant`'s session of `protocol` in `data_dir` and runs `script` to its end
/// on a virtual clock from 0, with the domain's oracle for the script's simulated teachers;
/// returns the session's log. The whole headless run for callers that show no progress and
/// play no recordings (tests, embedders): a script that plays WAV files needs
/// [`run_script`] with a speech pipeline.
pub fn run_session(
    protocol: crate::Protocol,
    data_dir: &Path,
    participant: &str,
    script: &Script,
) -> Result<PathBuf, ScriptError> {
    let oracle = tamer_teacher::oracle_for(protocol.domain.kind());
    let mut clock = VirtualClock::default();
    let mut session = Session::start(protocol, data_dir, participant, &clock)?;
    run_script(
        &mut session,
        &mut clock,
        script,
        None,
        Some(oracle),
        &mut |_, _, _| {},
    )?;
    Ok(session.log_path().to_owned())
}

/// Runs `session` to its end (or until the script aborts it) on `clock`.
///
/// `speech` is needed when the script plays WAV files or a teacher scores with the
/// sentiment model. `oracle` is the domain's oracle, needed when a block has a simulated
/// teacher (build it once with `tamer_teacher::oracle_for`). `on_stage` hears each new
/// stage (index, count, name), for a progress bar.
pub fn run_script(
    session: &mut Session,
    clock: &mut VirtualClock,
    script: &Script,
    speech: Option<&mut SpeechPipeline>,
    oracle: Option<Arc<dyn Oracle>>,
    on_stage: &mut dyn FnMut(usize, usize, &str),
) -> Result<RunSummary, ScriptError> {
    let file = script.source.display().to_string();
    if script.needs_speech() && speech.is_none() {
        return Err(ScriptError::NoSpeech { file });
    }
    if script.blocks.values().any(|b| b.teacher.is_some()) {
        session.watch_steps();
    }
    let started = clock.now();
    let mut ctx = Runner {
        script,
        speech,
        oracle,
        heard: HashMap::new(),
        summary: RunSummary::default(),
    };
    let total = session.stages().len();
    loop {
        let stage = session.current_stage();
        if let Some(s) = session.stages().get(stage) {
            on_stage(stage, total, &s.name());
        }
        let next = match session.view(clock).screen {
            Screen::Welcome { .. } => Next::Input(Input::Consent(script.consent)),
            Screen::Instructions { .. } | Screen::Debrief { .. } => Next::Input(Input::Continue),
            Screen::Questionnaire {
                instrument,
                condition,
                ..
            } => Next::Form(instrument.id.clone(), condition),
            Screen::Training { block } => Next::Train(block),
            Screen::Ended(_) => break,
        };
        match next {
            Next::Input(input) => {
                clock.advance(script.screen_seconds);
                step(session, input, clock)?;
            }
            Next::Form(id, condition) => {
                let answers =
                    script
                        .answers(&id, condition)
                        .ok_or_else(|| ScriptError::MissingAnswers {
                            file: file.clone(),
                            instrument: id.clone(),
                            after: condition.map(|c| format!(" after {c}")).unwrap_or_default(),
                        })?;
                clock.advance(script.screen_seconds);
                step(session, Input::Answers(answers), clock)?;
                if session.current_stage() == stage
                    && let Screen::Questionnaire {
                        problems: Some(p), ..
                    } = session.view(clock).screen
                {
                    return Err(ScriptError::AnswersRejected {
                        file,
                        instrument: id,
                        problems: p.to_owned(),
                    });
                }
            }
            Next::Train(block) => {
                train(session, clock, block, &mut ctx)?;
            }
        }
    }
    ctx.summary.seconds = clock.now() - started;
    Ok(ctx.summary)
}

/// What a run carries from block to block.
struct Runner<'s, 'p> {
    script: &'s Script,
    speech: Option<&'p mut SpeechPipeline>,
    oracle: Option<Arc<dyn Oracle>>,
    /// Results by utterance (see [`Script::reuse_transcripts`]).
    heard: HeardCache,
    summary: RunSummary,
}

impl Runner<'_, '_> {
    /// Transcribes and scores what the speech path hears of an utterance, or reuses a
    /// result for the same samples (see [`Script::reuse_transcripts`]).
    fn transcribe(&mut self, utterance: &Utterance) -> Result<Option<(String, f64)>, String> {
        let pipeline = self.speech.as_deref_mut().expect("checked at start");
        let key = samples_key(utterance.heard_samples());
        if let Some(known) = (self.heard.get(&key)).filter(|_| self.script.reuse_transcripts) {
            return Ok(known.clone());
        }
        self.summary.transcribed += 1;
        let heard = utterance.heard_samples();
        let result = pipeline
            .feedback_for(heard, utterance.onset, utterance.end)
            .map(|f| f.map(|f| (f.transcript, f.score)))
            .map_err(|e| crate::error_text(&e));
        if let Ok(known) = &result {
            self.heard.insert(key, known.clone());
        }
        result
    }

    /// Transcribes and scores a detected utterance: what the session hears of it. A value
    /// computed at the pause it closed at is taken, as the live speech thread takes it.
    fn hear(&mut self, utterance: &Utterance, at_pause: Option<HeardText>) -> UtteranceEvent {
        let result = at_pause.map_or_else(|| self.transcribe(utterance), Ok);
        let event = utterance_event(result, utterance.onset, utterance.end);
        match &event {
            UtteranceEvent::Scored {
                transcript, score, ..
            } => self.summary.utterances.push((transcript.clone(), *score)),
            _ => self.summary.discarded += 1,
        }
        event
    }

    /// A recording played from block time `start` (seconds): what the session receives,
    /// and when (the onsets at once, each utterance for scoring at its close; a turn that
    /// ends at a pause closes `scoring_seconds` after it, or once its silence has passed).
    fn play(&mut self, audio: &Audio16k, start: f64, mode: &SegmentMode) -> Vec<(Micros, Due)> {
        let scoring_seconds = self.script.scoring_seconds;
        let heard = capture(audio, start, mode, scoring_seconds, |paused| {
            self.transcribe(paused)
        });
        heard
            .into_iter()
            .map(|(at, heard)| match heard {
                Heard::Started(onset) => (
                    micros(at),
                    Due::Input(BlockInput::Utterance(UtteranceEvent::SpeechStarted {
                        onset,
                    })),
                ),
                Heard::Closed(u, at_pause) => (micros(at), Due::Score(u, at_pause)),
            })
            .collect()
    }
}

/// What the participant does next.
enum Next {
    Input(Input),
    Form(String, Option<Condition>),
    Train(Block),
}

/// The session in a training stage, as the chair the script sits in. Block times are the
/// training loop's; the clock is set to the session time they stand for.
struct SessionChair<'a> {
    session: &'a mut Session,
    clock: &'a mut VirtualClock,
    stage: usize,
    /// Session time of block time 0.
    origin: f64,
    /// The recording of the utterance report the occupant just handed over (see
    /// [`ScriptOccupant::recording`]).
    recording: &'a Cell<Option<Recording>>,
}

impl SessionChair<'_> {
    /// Moves the clock to block time `at`.
    fn set_clock(&mut self, at: Micros) {
        let offset = self.session.time(&*self.clock) - self.clock.now();
        self.clock.advance_to(self.origin + seconds(at) - offset);
    }
}

impl Chair for SessionChair<'_> {
    type Error = ScriptError;

    fn next_wakeup(&self) -> Option<Micros> {
        self.session.training()?.next_wakeup()
    }

    fn advance(&mut self, at: Micros) -> Result<(), ScriptError> {
        self.set_clock(at);
        Ok(step(self.session, Input::Tick, &*self.clock)?)
    }

    fn input(&mut self, at: Micros, input: BlockInput) -> Result<(), ScriptError> {
        self.set_clock(at);
        let offset = self.session.time(&*self.clock) - self.clock.now();
        let input = match input {
            BlockInput::Key(key) => Input::Key(key),
            BlockInput::Utterance(u) => {
                let u = u.shifted(self.origin - offset);
                match self.recording.take() {
                    Some(recording) => Input::Recorded(u, recording),
                    None => Input::Utterance(u),
                }
            }
            BlockInput::Experimenter(c) => Input::Experimenter(c),
        };
        Ok(step(self.session, input, &*self.clock)?)
    }

    fn take_shown_steps(&mut self) -> Vec<ShownStep> {
        self.session.take_shown_steps()
    }

    fn in_block(&self) -> bool {
        self.session.current_stage() == self.stage && self.session.outcome().is_none()
    }
}

/// The script's simulated teacher in one block.
struct ScriptTeacher<'s> {
    participant: SimulatedParticipant,
    spec: &'s TeacherScript,
    /// The bank's ratings, when the teacher scores with them.
    bank: Option<BankRatingScorer>,
    /// Clips in turn, by sign.
    next_clip: [usize; 2],
}

/// The script in one block: its timed events, recordings and simulated teacher.
struct ScriptOccupant<'a, 's, 'p> {
    ctx: &'a mut Runner<'s, 'p>,
    plan: &'s BlockScript,
    mode: SegmentMode,
    queue: Planned<Due>,
    teacher: Option<ScriptTeacher<'s>>,
    /// Where [`Occupant::pop_due`] leaves the recording of the utterance report it returns,
    /// for the chair to pass to the session with it (the training loop's inputs carry no
    /// audio, and the chair takes each input at once).
    recording: &'a Cell<Option<Recording>>,
}

impl ScriptOccupant<'_, '_, '_> {
    fn push(&mut self, time: Micros, due: Due) {
        self.queue.push(time, due);
    }
}

/// What the teacher's phrases become: a recording of the verdict's sign through the
/// capture pipeline, Whisper and the sentiment model, or the phrase's text scored.
struct ScriptSeam<'a, 's, 'p> {
    ctx: &'a mut Runner<'s, 'p>,
    mode: &'a SegmentMode,
    spec: &'s TeacherScript,
    bank: Option<&'a mut BankRatingScorer>,
    next_clip: &'a mut [usize; 2],
    /// Recorded inputs that are not final yet (utterances to transcribe).
    pending: Vec<(Micros, Due)>,
}

impl SpeechSeam for ScriptSeam<'_, '_, '_> {
    fn speak(&mut self, utterance: &TeacherUtterance, rating: i8) -> Result<Spoken, String> {
        let timing = modelled_speech_timing(self.ctx.script.scoring_seconds);
        let Some(clips) = &self.spec.clips else {
            return match self.bank.as_deref_mut() {
                Some(bank) => ModelledSpeech::new(bank, timing).speak(utterance, rating),
                None => {
                    let pipeline = self.ctx.speech.as_deref().expect("checked at start");
                    let scorer = ModelScorer(pipeline);
                    ModelledSpeech::new(scorer, timing).speak(utterance, rating)
                }
            };
        };
        let onset = micros(utterance.onset);
        if rating == 0 {
            return Ok(Spoken {
                end: onset,
                inputs: Vec::new(),
            });
        }
        let (list, next) = if rating > 0 {
            (&clips.positive, &mut self.next_clip[0])
        } else {
            (&clips.negative, &mut self.next_clip[1])
        };
        let script = self.ctx.script;
        let audio = script.wav(&list[*next % list.len()]);
        *next += 1;
        let start = seconds(onset);
        let heard = self.ctx.play(audio, start, self.mode);
        self.pending.extend(heard);
        Ok(Spoken {
            end: micros(start + audio.duration()),
            inputs: Vec::new(),
        })
    }
}

/// When the session hears of a phrase spoken into the voice detector, with Whisper and the
/// scorer taking `scoring_seconds` from the pause the detector reports `pause_s` after the
/// speech ends: the onset once the detector has heard `min_speech_s` of speech, the score
/// when the scoring finishes or `end_turn_silence_s` after the end, whichever is later,
/// since a phrase is a finished sentence and its turn ends at the pause (with
/// `end_turn_at_pause` off, the detector's close `hangover_s` after the end takes the
/// place of the silence). The simulator and headless scripts both use it.
pub fn modelled_speech_timing(scoring_seconds: f64) -> SpeechTiming {
    let vad = VadConfig::default();
    SpeechTiming {
        onset_report_seconds: vad.min_speech_s,
        close_seconds: vad.hangover_s,
        pause_report_seconds: Some(vad.pause_s),
        scoring_seconds,
        turn_end_seconds: SegmentMode::Vad(vad.clone()).turn_end_silence(),
    }
}

/// The installed sentiment model as a simulated speaker's scorer.
struct ModelScorer<'a>(&'a SpeechPipeline);

impl SentimentScorer for ModelScorer<'_> {
    fn score(&mut self, text: &str) -> Result<f64, String> {
        self.0
            .scorer()
            .score(text)
            .map_err(|e| crate::error_text(&e))
    }
}

impl Occupant for ScriptOccupant<'_, '_, '_> {
    type Error = ScriptError;

    fn next_at(&self) -> Option<Micros> {
        self.queue.next_at()
    }

    fn watch(&mut self, shown: &[ShownStep]) -> Result<(), ScriptError> {
        let Some(teacher) = self.teacher.as_mut() else {
            return Ok(());
        };
        if shown.is_empty() {
            return Ok(());
        }
        let mut seam = ScriptSeam {
            ctx: self.ctx,
            mode: &self.mode,
            spec: teacher.spec,
            bank: teacher.bank.as_mut(),
            next_clip: &mut teacher.next_clip,
            pending: Vec::new(),
        };
        let reactions = teacher
            .participant
            .react(shown, &mut seam)
            .map_err(|problem| ScriptError::Invalid {
                file: seam.ctx.script.source.display().to_string(),
                field: "teacher".into(),
                problem,
            })?;
        let pending = std::mem::take(&mut seam.pending);
        for (at, input) in reactions {
            self.push(at, Due::Input(input));
        }
        for (at, due) in pending {
            self.push(at, due);
        }
        Ok(())
    }

    fn pop_due(&mut self, at: Micros) -> Result<Option<BlockInput>, ScriptError> {
        while let Some((time, due)) = self.queue.pop_due(at) {
            match due {
                Due::Script(i) => {
                    let e = &self.plan.events[i];
                    if let Some(key) = &e.key {
                        self.push(time, Due::Input(BlockInput::Key(key.clone())));
                    } else if let Some(wav) = &e.wav {
                        self.push(time, Due::Wav(wav.clone()));
                    } else if let Some(c) = e.experimenter {
                        self.push(time, Due::Input(BlockInput::Experimenter(c.command())));
                    }
                    if let Some(period) = self.plan.repeat_every {
                        self.push(time + micros(period), Due::Script(i));
                    }
                }
                Due::Wav(path) => {
                    let script = self.ctx.script;
                    for (t, due) in self.ctx.play(script.wav(&path), seconds(time), &self.mode) {
                        self.push(t, due);
                    }
                }
                Due::Score(utterance, at_pause) => {
                    let heard = self.ctx.hear(&utterance, at_pause);
                    let at = micros(utterance.value_ready_at(self.ctx.script.scoring_seconds));
                    self.push(at, Due::Heard(heard, Recording::from(utterance)));
                }
                Due::Heard(event, recording) => {
                    self.recording.set(Some(recording));
                    return Ok(Some(BlockInput::Utterance(event)));
                }
                Due::Input(input) => {
                    if matches!(input, BlockInput::Key(_)) {
                        self.ctx.summary.keys += 1;
                    }
                    return Ok(Some(input));
                }
            }
        }
        Ok(None)
    }
}

/// The plan of a block the script says nothing about.
static NO_EVENTS: BlockScript = BlockScript {
    events: Vec::new(),
    repeat_every: None,
    teacher: None,
};

/// Drives one training block until the session leaves it.
fn train(
    session: &mut Session,
    clock: &mut VirtualClock,
    block: Block,
    ctx: &mut Runner<'_, '_>,
) -> Result<(), ScriptError> {
    let script = ctx.script;
    let stage = session.current_stage();
    let Some(origin) = session.training().map(|t| t.caller_time(0)) else {
        return Ok(());
    };
    let protocol = session.protocol();
    let mode = protocol.microphone.segment_mode();
    let plan = script.block(block).unwrap_or(&NO_EVENTS);
    let teacher = match (&plan.teacher, &ctx.oracle) {
        (Some(t), Some(oracle)) => {
            let number = crate::participant_number(session.participant())?;
            let seed = RunSeeds::new(protocol.seed, u64::from(number))
                .block(block)
                .teacher(t.seed);
            let invalid = |problem| ScriptError::Invalid {
                file: script.source.display().to_string(),
                field: "teacher.person".into(),
                problem,
            };
            let person = t.person.model().map_err(invalid)?;
            let voice = block.condition().spoken().then(|| {
                let voice = Voice {
                    bank: PhraseBank::builtin(),
                    seconds_per_word: t.seconds_per_word,
                    min_gap_seconds: t.min_gap_seconds,
                    advice: None,
                };
                match session.training().is_some_and(|t| t.takes_advice()) {
                    true => voice.advising(protocol.domain.kind()),
                    false => voice,
                }
            });
            let participant =
                SimulatedParticipant::new(oracle.clone(), person, seed, &protocol.keys, voice)
                    .map_err(invalid)?;
            Some(ScriptTeacher {
                participant,
                spec: t,
                bank: (t.scorer == TeacherScorer::Bank)
                    .then(|| BankRatingScorer(PhraseBank::builtin())),
                next_clip: [0, 0],
            })
        }
        _ => None,
    };
    let recording = Cell::new(None);
    let mut occupant = ScriptOccupant {
        ctx,
        plan,
        mode,
        queue: Planned::default(),
        teacher,
        recording: &recording,
    };
    for (i, e) in plan.events.iter().enumerate() {
        occupant.push(micros(e.at), Due::Script(i));
    }
    let mut chair = SessionChair {
        session,
        clock,
        stage,
        origin,
        recording: &recording,
    };
    sit(&mut chair, &mut occupant)
}
