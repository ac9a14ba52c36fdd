//! Protocol files: everything a study session needs to know, in one JSON file.
//!
//! See the crate documentation for the schema. Loading goes through
//! [`Protocol::load`] (or [`Protocol::from_json`]), which parses with unknown fields
//! refused, then [`Protocol::validate`]s every value, so an error names the file, the field
//! (as a path such as `conditions[2].learner.noise.c`) and what is allowed.

use crate::StudyError;
use crate::order::OrderPolicy;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
pub use tamer_env::Domain;
use tamer_learner::{Condition, LearnerConfig, LearnerPresets};
use tamer_questionnaires::Instrument;

/// A whole study protocol, as read from `study_protocols/<id>.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Protocol {
    /// Lower-case id (letters, digits, `-`, `_`); names the data folder `<data>/<id>/`.
    pub id: String,
    /// What the experimenter sees in listings.
    pub title: String,
    /// The environment the participant teaches in (the between-subjects factor).
    pub domain: Domain,
    /// How often the agent acts, steps per second on the session clock.
    pub step_rate_hz: f64,
    /// Base seed: episode starts, learner weights and random orders derive from it.
    #[serde(default)]
    pub seed: u64,
    /// Which presets the conditions' learners start from: the tuned study's (the default)
    /// or the paper's.
    #[serde(default)]
    pub learner_presets: LearnerPresets,
    /// The within-subjects conditions, each with its learner.
    pub conditions: Vec<ConditionSpec>,
    /// How each participant's condition order is chosen.
    pub order: OrderPolicy,
    /// The practice block before the first condition (not part of the data).
    pub practice: Practice,
    /// When a condition's training ends.
    pub training: TrainingBudget,
    /// How the trained agent is scored after each condition.
    pub evaluation: Evaluation,
    /// How long the simulation halts for feedback in the pause conditions.
    pub pauses: Pauses,
    /// Keyboard key name -> feedback value in [-2, 2].
    pub keys: BTreeMap<String, f64>,
    /// How the microphone decides when the participant is speaking.
    pub microphone: MicrophoneMode,
    /// Keep each utterance's audio as a WAV beside the log (`audio/` in the participant's
    /// folder), so transcripts can be checked and re-scored later. A voice is personal data:
    /// the consent screen says whether it is kept ([`Protocol::consent_text`]).
    #[serde(default = "keep_audio")]
    pub save_utterance_audio: bool,
    /// Which questionnaires come when.
    pub questionnaires: QuestionnaireSchedule,
    /// Texts shown on the welcome, instruction and debrief screens.
    #[serde(default)]
    pub texts: Texts,
    /// Where each setting comes from, by its path in the file ([`crate::sources`]): the
    /// paper's section, or "not in the paper" and why. Every key must name a setting.
    #[serde(default)]
    pub sources: BTreeMap<String, String>,
    /// The file the protocol came from (set by the loader, not read from the file).
    #[serde(skip)]
    pub source: PathBuf,
    /// The file's text as loaded: a session log keeps it, so that what ran can be known
    /// after the file is edited (set by the loader).
    #[serde(skip)]
    pub text: String,
}

/// One condition and the learner it trains.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConditionSpec {
    /// Which of the four conditions.
    pub condition: Condition,
    /// The learner; absent means the condition's preset from the protocol's
    /// `learner_presets`. A partial object is merged over that same preset when the file is
    /// loaded, so changing one field of a Deep TAMER condition keeps it a Deep TAMER learner.
    #[serde(default)]
    pub learner: Option<LearnerConfig>,
}

/// What one practice "iteration" is. The paper says participants "practiced training for 10
/// iterations"; an episode is the best-supported reading (the default), agent steps the other.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PracticeUnit {
    /// One episode of the domain.
    #[default]
    Episodes,
    /// One agent step.
    Steps,
}

/// The practice block: a throw-away learner, shown after the instructions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Practice {
    /// How many iterations (the paper: 10); 0 skips practice.
    pub iterations: u32,
    /// What an iteration is.
    #[serde(default)]
    pub unit: PracticeUnit,
    /// Which condition's feedback channel and learner to practise with.
    pub condition: Condition,
    /// The practice learner; absent means the condition's practice preset from the
    /// protocol's `learner_presets` ([`Condition::practice_learner_from`]: the tuned one
    /// makes random moves on MountainCar, to measure the reaction delay on varied
    /// behaviour). A partial object is merged over that preset when the file is loaded.
    #[serde(default)]
    pub learner: Option<LearnerConfig>,
}

/// When a condition's training ends: after `episodes` episodes or `minutes` of training
/// time, whichever comes first; at least one must be given.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingBudget {
    /// Completed episodes after which training ends.
    #[serde(default)]
    pub episodes: Option<u32>,
    /// Minutes of training time (clock time on the training screen, pauses for feedback
    /// included, experimenter pauses excluded) after which training ends.
    #[serde(default)]
    pub minutes: Option<f64>,
}

/// The score of a trained agent.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Evaluation {
    /// Greedy episodes run after each condition; the score is their mean return (paper: 20).
    pub runs: u32,
}

/// The halts of the pause conditions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pauses {
    /// Deep TAMER with pauses: seconds the simulation halts after each key feedback
    /// (the paper: "a few seconds").
    pub key_pause_seconds: f64,
}

/// How speech is delimited.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MicrophoneMode {
    /// The voice activity detector finds utterances.
    VoiceActivity,
    /// An utterance lasts while the push-to-talk key is held.
    PushToTalk,
}

impl MicrophoneMode {
    /// How the capture pipeline cuts utterances in this mode.
    pub fn segment_mode(self) -> tamer_audio::SegmentMode {
        match self {
            MicrophoneMode::VoiceActivity => {
                tamer_audio::SegmentMode::Vad(tamer_audio::VadConfig::default())
            }
            MicrophoneMode::PushToTalk => {
                tamer_audio::SegmentMode::PushToTalk(tamer_audio::PushToTalkConfig::default())
            }
        }
    }
}

/// Questionnaires by instrument id (files in `dir`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuestionnaireSchedule {
    /// The instruments folder, relative to the protocol file.
    #[serde(default = "default_questionnaire_dir")]
    pub dir: PathBuf,
    /// Before the practice (the paper: nars, teaching_experience, mini_ipip; plus demographics).
    pub pre: Vec<String>,
    /// After each condition (the paper: sus, nasa_tlx).
    pub post_condition: Vec<String>,
    /// After the last condition, before the debrief.
    #[serde(default)]
    pub post_study: Vec<String>,
}

fn keep_audio() -> bool {
    true
}

/// Added to the consent screen when the protocol keeps each utterance's audio.
pub const AUDIO_KEPT_NOTICE: &str = "Your voice is recorded: the audio of what you say to the \
     agent is saved with your session data, so that what was heard can be checked later. \
     It is deleted with the rest of your data if you ask.";

/// Added to the consent screen when it does not.
pub const AUDIO_NOT_KEPT_NOTICE: &str = "Your voice is not recorded: what you say to the agent \
     is transcribed as you speak, and only the words are kept.";

fn default_questionnaire_dir() -> PathBuf {
    PathBuf::from("questionnaires")
}

/// Screen texts; every field has a neutral default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Texts {
    /// The welcome and consent screen.
    pub welcome: String,
    /// Before the practice block.
    pub practice: String,
    /// Before a key-feedback condition.
    pub keys: String,
    /// Before a spoken-feedback condition.
    pub speech: String,
    /// Added before a pause condition.
    pub pauses: String,
    /// Added before a condition whose learner takes spoken advice.
    pub advice: String,
    /// The last screen.
    pub debrief: String,
}

impl Default for Texts {
    fn default() -> Self {
        Self {
            welcome: "Welcome. You will teach a learning agent by giving it feedback. \
                      Participation is voluntary and you may stop at any time."
                .into(),
            practice: "First, a short practice round. It is not recorded as data.".into(),
            keys: "Give feedback with the keys: positive when the agent does well, \
                   negative when it does badly."
                .into(),
            speech: "Give feedback by speaking: tell the agent how well it is doing.".into(),
            pauses: "The agent pauses while you give feedback.".into(),
            advice: "You can also tell it what to do, in words like \"go left\": it follows \
                     your advice for a moment and learns from it."
                .into(),
            debrief: "Thank you for taking part.".into(),
        }
    }
}

/// A protocol field whose value is out of range: the path and what is allowed.
fn invalid(
    protocol: &Protocol,
    field: impl Into<String>,
    allowed: impl Into<String>,
) -> StudyError {
    StudyError::InvalidProtocol {
        file: protocol.source.display().to_string(),
        field: field.into(),
        allowed: allowed.into(),
    }
}

impl Protocol {
    /// Reads, parses and validates a protocol file (questionnaire ids are checked against
    /// the instrument files).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, StudyError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| StudyError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_json(&text, path)
    }

    /// Parses and validates protocol text; `source` names the file in errors and anchors
    /// the questionnaire folder.
    pub fn from_json(text: &str, source: &Path) -> Result<Self, StudyError> {
        let parse_error = |path: String, message: String| StudyError::ProtocolParse {
            file: source.display().to_string(),
            field: path,
            message,
        };
        let de = &mut serde_json::Deserializer::from_str(text);
        let mut protocol: Protocol = serde_path_to_error::deserialize(de)
            .map_err(|e| parse_error(e.path().to_string(), e.inner().to_string()))?;
        protocol.source = source.to_owned();
        protocol.text = text.to_owned();
        let raw: serde_json::Value =
            serde_json::from_str(text).map_err(|e| parse_error(String::new(), e.to_string()))?;
        protocol
            .merge_partial_learners(&raw)
            .map_err(|(path, e)| parse_error(path, e.to_string()))?;
        protocol.validate()?;
        if let Some(key) = crate::sources::stale_source(&raw, &protocol.sources) {
            return Err(invalid(
                &protocol,
                format!("sources.{key}"),
                "the path of a setting in this file, with [*] for every index of a list, \
                 e.g. conditions[*].learner.noise.c",
            ));
        }
        Ok(protocol)
    }

    /// Replaces each condition's learner, and practice's, which serde filled from the `nlp`
    /// defaults, by its file section merged over its own preset. The error carries the
    /// section's path in the file.
    fn merge_partial_learners(
        &mut self,
        raw: &serde_json::Value,
    ) -> Result<(), (String, serde_json::Error)> {
        let env = self.domain.kind();
        let merged = |partial: &serde_json::Value, preset: LearnerConfig| {
            let mut merged = serde_json::to_value(preset)?;
            merge_json(&mut merged, partial);
            serde_json::from_value(merged)
        };
        for (i, spec) in self.conditions.iter_mut().enumerate() {
            if let Some(partial) = raw["conditions"][i].get("learner") {
                let preset = spec.condition.learner_from(self.learner_presets, env);
                spec.learner = Some(
                    merged(partial, preset).map_err(|e| (format!("conditions[{i}].learner"), e))?,
                );
            }
        }
        if let Some(partial) = raw["practice"].get("learner") {
            let preset = (self.practice.condition).practice_learner_from(self.learner_presets, env);
            self.practice.learner =
                Some(merged(partial, preset).map_err(|e| ("practice.learner".to_owned(), e))?);
        }
        Ok(())
    }

    /// The settings of the file that its `sources` do not account for (see
    /// [`crate::sources`]); a replication protocol has none.
    pub fn uncited_settings(&self) -> Vec<String> {
        match serde_json::from_str::<serde_json::Value>(&self.text) {
            Ok(raw) => crate::sources::uncited(&raw, &self.sources),
            Err(_) => Vec::new(),
        }
    }

    /// The SHA-256 of the protocol's text, in hex: what a session log records to notice a
    /// protocol edited between a session's start and its resumption.
    pub fn sha256(&self) -> String {
        use sha2::{Digest, Sha256};
        format!("{:x}", Sha256::digest(self.text.as_bytes()))
    }

    /// The welcome and consent screen's text: `texts.welcome`, then whether the participant's
    /// voice is kept ([`AUDIO_KEPT_NOTICE`] or [`AUDIO_NOT_KEPT_NOTICE`]). Generated from
    /// `save_utterance_audio` rather than written in each file, so what the participant
    /// consents to cannot disagree with what the session does.
    pub fn consent_text(&self) -> String {
        let notice = match self.save_utterance_audio {
            true => AUDIO_KEPT_NOTICE,
            false => AUDIO_NOT_KEPT_NOTICE,
        };
        format!("{}\n\n{notice}", self.texts.welcome)
    }

    /// The questionnaire folder, resolved against the protocol file's folder.
    pub fn questionnaire_dir(&self) -> PathBuf {
        let base = self.source.parent().unwrap_or(Path::new("."));
        base.join(&self.questionnaires.dir)
    }

    /// Loads one scheduled instrument by id.
    pub fn instrument(&self, id: &str) -> Result<Instrument, StudyError> {
        Ok(Instrument::load(
            self.questionnaire_dir().join(format!("{id}.json")),
        )?)
    }

    /// The spec of the condition with this id in the protocol's list.
    pub fn condition(&self, condition: Condition) -> Option<&ConditionSpec> {
        self.conditions.iter().find(|c| c.condition == condition)
    }

    /// The learner `condition` trains on this protocol's domain: its spec's learner
    /// section, or the condition's preset from `learner_presets` (also for a condition the
    /// protocol does not list, such as the practice block's).
    pub fn learner_for(&self, condition: Condition) -> LearnerConfig {
        self.condition(condition)
            .and_then(|s| s.learner.clone())
            .unwrap_or_else(|| condition.learner_from(self.learner_presets, self.domain.kind()))
    }

    /// The throw-away learner of the practice block: the practice section's learner, or
    /// the practice condition's practice preset from `learner_presets`.
    pub fn practice_learner(&self) -> LearnerConfig {
        self.practice.learner.clone().unwrap_or_else(|| {
            (self.practice.condition)
                .practice_learner_from(self.learner_presets, self.domain.kind())
        })
    }

    /// Checks a learner section given at `path` in the file; the error names its bad field.
    fn check_learner(&self, path: &str, learner: Option<&LearnerConfig>) -> Result<(), StudyError> {
        match learner.map(LearnerConfig::validate) {
            Some(Err(tamer_learner::LearnerError::InvalidConfig { field, reason })) => {
                Err(invalid(self, format!("{path}.{field}"), reason))
            }
            _ => Ok(()),
        }
    }

    /// Checks every value; the error names the first bad field and what is allowed.
    pub fn validate(&self) -> Result<(), StudyError> {
        let id_ok = !self.id.is_empty()
            && self
                .id
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_');
        if !id_ok {
            return Err(invalid(
                self,
                "id",
                "a non-empty id of lower-case letters, digits, '-' and '_'",
            ));
        }
        if let Err(e) = self.domain.make() {
            return Err(invalid(self, "domain.params", e.to_string()));
        }
        if !(self.step_rate_hz.is_finite()
            && self.step_rate_hz > 0.0
            && self.step_rate_hz <= 1000.0)
        {
            return Err(invalid(
                self,
                "step_rate_hz",
                "a number of steps per second in (0, 1000], e.g. 10",
            ));
        }
        if self.conditions.is_empty() {
            return Err(invalid(
                self,
                "conditions",
                format!(
                    "at least one of {}",
                    Condition::ALL.map(Condition::id).join(", ")
                ),
            ));
        }
        for (i, spec) in self.conditions.iter().enumerate() {
            if self.conditions[..i]
                .iter()
                .any(|c| c.condition == spec.condition)
            {
                return Err(invalid(
                    self,
                    format!("conditions[{i}].condition"),
                    format!("each condition once; '{}' is repeated", spec.condition),
                ));
            }
            self.check_learner(&format!("conditions[{i}].learner"), spec.learner.as_ref())?;
        }
        self.check_learner("practice.learner", self.practice.learner.as_ref())?;
        self.order.validate(self)?;
        if self.training.episodes.is_none() && self.training.minutes.is_none() {
            return Err(invalid(
                self,
                "training",
                "`episodes` (a whole number > 0), `minutes` (> 0), or both",
            ));
        }
        if self.training.episodes == Some(0) {
            return Err(invalid(self, "training.episodes", "a whole number > 0"));
        }
        if let Some(m) = self.training.minutes
            && !(m.is_finite() && m > 0.0)
        {
            return Err(invalid(self, "training.minutes", "a number of minutes > 0"));
        }
        if self.evaluation.runs == 0 {
            return Err(invalid(
                self,
                "evaluation.runs",
                "a whole number > 0 (the paper: 20)",
            ));
        }
        let p = self.pauses.key_pause_seconds;
        if !(p.is_finite() && (0.0..=60.0).contains(&p)) {
            return Err(invalid(
                self,
                "pauses.key_pause_seconds",
                "seconds in [0, 60], e.g. 2",
            ));
        }
        if self.keys.is_empty() {
            return Err(invalid(
                self,
                "keys",
                "at least one key, e.g. {\"Right\": 1, \"Left\": -1}",
            ));
        }
        for (key, value) in &self.keys {
            if key.is_empty() || !(value.is_finite() && (-2.0..=2.0).contains(value)) {
                return Err(invalid(
                    self,
                    format!("keys.{key}"),
                    "a non-empty key name with a feedback value in [-2, 2]",
                ));
            }
        }
        let dir = self.questionnaire_dir();
        let schedule = [
            ("pre", &self.questionnaires.pre),
            ("post_condition", &self.questionnaires.post_condition),
            ("post_study", &self.questionnaires.post_study),
        ];
        for (name, ids) in schedule {
            for (i, id) in ids.iter().enumerate() {
                let file = dir.join(format!("{id}.json"));
                if !file.is_file() {
                    return Err(invalid(
                        self,
                        format!("questionnaires.{name}[{i}]"),
                        format!(
                            "an instrument id with a file in {}: {}",
                            dir.display(),
                            available_instruments(&dir)
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Merges `patch` into `base`: objects field by field, anything else replaced.
fn merge_json(base: &mut serde_json::Value, patch: &serde_json::Value) {
    match (base, patch) {
        (serde_json::Value::Object(base), serde_json::Value::Object(patch)) => {
            for (key, value) in patch {
                match base.get_mut(key) {
                    Some(slot) => merge_json(slot, value),
                    None => {
                        base.insert(key.clone(), value.clone());
                    }
                }
            }
        }
        (base, patch) => *base = patch.clone(),
    }
}

/// The instrument ids in a folder, for error messages.
fn available_instruments(dir: &Path) -> String {
    let mut ids: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let p = e.path();
            if p.extension()? != "json" {
                return None;
            }
            Some(p.file_stem()?.to_string_lossy().into_owned())
        })
        .collect();
    ids.sort();
    if ids.is_empty() {
        "(none found: check `questionnaires.dir`)".into()
    } else {
        ids.join(", ")
    }
}

/// Loads every `*.json` protocol in a folder (not its subfolders), in file-name order.
pub fn load_protocol_dir(dir: impl AsRef<Path>) -> Result<Vec<Protocol>, StudyError> {
    let dir = dir.as_ref();
    let io = |source| StudyError::Io {
        path: dir.to_owned(),
        source,
    };
    let mut paths = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let path = entry.map_err(io)?.path();
        if path.is_file() && path.extension().is_some_and(|e| e == "json") {
            paths.push(path);
        }
    }
    paths.sort();
    paths.iter().map(Protocol::load).collect()
}
