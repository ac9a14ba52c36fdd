//! The user study engine: protocol files, condition orders, a clock seam, crash-safe session
//! logs and the session state machine (paper, Section IV).
//!
//! # Protocol file schema (`study_protocols/<name>.json`)
//! Unknown fields are refused; errors name the file, the field path and the allowed values.
//! ```json
//! {
//!   "id": "mountain-car",               // data go to <data>/<id>/<participant>/session.jsonl
//!   "title": "...",
//!   "domain": {"env": "mountain-car",   // or "reach"; params: the env's config, all optional,
//!              "params": {"max_episode_steps": 200}},  // episode length included
//!   "step_rate_hz": 10.0,               // agent steps per second for people
//!   "seed": 2021,                       // episode starts, learner weights, random orders
//!   "learner_presets": "tuned",         // | "paper": what absent or partial learners start from
//!   "conditions": [{"condition": "deep-tamer"},         // deep-tamer | deep-tamer-pauses |
//!                  {"condition": "nlp", "learner": {}}], // nlp | nlp-pauses; learner: a
//!                                       // tamer_learner::LearnerConfig, absent = the preset,
//!                                       // partial = merged over the condition's preset
//!   "order": {"policy": "latin-square"},// | {"policy": "seeded-random", "seed": 0}
//!                                       // | {"policy": "fixed", "order": ["nlp", ...]}
//!   "practice": {"iterations": 10, "unit": "episodes", "condition": "deep-tamer"},
//!                                       // also measures the reaction delay that the
//!                                       // presets' credit (`fit_to_teacher`) centres on;
//!                                       // "learner": optional, as a condition's, over the
//!                                       // practice preset (random moves on MountainCar)
//!   "training": {"episodes": 15, "minutes": 8.0},       // either or both; first reached ends
//!   "evaluation": {"runs": 20},         // greedy episodes after each condition; mean return
//!   "pauses": {"key_pause_seconds": 2.0},                // speech pauses: onset to scoring
//!   "keys": {"ArrowUp": 1.0, "ArrowDown": -1.0},        // key name -> feedback in [-2, 2]
//!   "microphone": "voice-activity",     // | "push-to-talk"
//!   "save_utterance_audio": true,       // default: each utterance's audio as a WAV in
//!                                       // <participant>/audio/ (see `recordings`); the
//!                                       // consent screen says whether it is kept
//!   "questionnaires": {"dir": "questionnaires",          // relative to the protocol file
//!                      "pre": ["nars", "teaching_experience", "mini_ipip", "demographics"],
//!                      "post_condition": ["sus", "nasa_tlx"], "post_study": []},
//!   "texts": {"welcome": "...", "practice": "...", "keys": "...", "speech": "...",
//!             "pauses": "...", "debrief": "..."},       // optional, each with a default
//!   "sources": {"evaluation.runs": "Section V: 20 runs"} // optional: where settings come
//! }                                     // from (see `sources`)
//! ```
//! Two families are shipped. `study_protocols/paper/` is the paper as written, every setting
//! cited to its section or marked "not in the paper" in `sources`. `study_protocols/*.json`
//! is the tuned study: the paper's design with the tuned learners (`learner_presets`
//! "tuned") and a balanced Latin square. The paper leaves the training budget and the pause
//! length open ("a few seconds"); both families choose 15 episodes or 8 minutes (mountain
//! car), 40 episodes or 9 minutes (reach) and 2 s.
//!
//! # Running a session
//! [`Session::start`] (or [`Session::resume`]) opens the log; [`step`] applies one [`Input`]
//! at the [`Clock`]'s time; [`Session::view`] says what to show.
#![warn(missing_docs)]

pub mod clock;
pub mod codebook;
mod error;
pub mod export;
pub mod headless;
pub mod markers;
pub mod order;
pub mod participant_data;
pub mod pilot;
pub mod protocol;
pub mod provenance;
pub mod record;
pub mod recorded;
pub mod recordings;
pub mod session;
pub mod sources;

pub use clock::{Clock, SystemClock, VirtualClock};

/// An error with its causes, `error: cause: ...`, for a place that shows one string:
/// errors keep their causes' text out of their own message.
pub fn error_text(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut cause = error.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}
pub use error::StudyError;
pub use headless::{
    RunSummary, Script, ScriptError, modelled_speech_timing, run_script, run_session,
};
pub use markers::{MarkerSink, MarkerStream};
pub use order::{OrderPolicy, PlanRow, participant_id, participant_number, williams_square};
pub use participant_data::ParticipantData;
pub use protocol::{
    ConditionSpec, Domain, Evaluation, MicrophoneMode, Pauses, Practice, PracticeUnit, Protocol,
    QuestionnaireSchedule, Texts, TrainingBudget, load_protocol_dir,
};
pub use provenance::{AudioSource, Build, Provenance};
pub use record::{
    Durability, Event, FeedbackSource, LogContents, Record, SessionLog, log_path, read_log,
};
pub use recorded::{NO_WORDS, RecordedSpeech, utterance_event};
pub use recordings::Recording;
pub use session::{
    Block, ExperimenterCommand, Input, Outcome, Screen, Session, ShownStep, Stage, Status,
    UtteranceEvent, View, stages, step, superseded,
};
