//! The one training loop, driven by the study engine with a participant's inputs and by
//! the simulator with a simulated person in the chair.
//!
//! - [`TrainingLoop`] is one block of training (practice or a condition): the environment,
//!   the learner, stepping on the caller's clock, the pause conditions' halts, the moment
//!   feedback reaches the learner, replay, greedy evaluation and the practice-based
//!   reaction-delay fit. `tamer-study`'s session engine wraps it and logs what it reports.
//! - [`seeds`] derives every seed a run uses.
//! - [`chair`] seats an [`Occupant`] (a simulated participant, a headless script) in
//!   front of a [`Chair`] (the loop itself, or a whole session) on a virtual clock.
//! - [`participant`] is the simulated person: an oracle through a person model, pressing
//!   the protocol's keys or speaking phrases through a [`SpeechSeam`].
//! - [`simulation`] runs a simulated seed exactly as a study block would: practice, fit,
//!   training, evaluation.
#![warn(missing_docs)]

pub mod chair;
mod evaluation;
pub mod participant;
pub mod seeds;
pub mod simulation;
mod training_loop;

pub use chair::{Chair, Occupant, sit};
pub use evaluation::{Evaluation, REACH_SUCCESS_RADIUS, evaluate, gripper_distance};
pub use participant::{
    ModelledSpeech, Planned, Reaction, SimulatedOccupant, SimulatedParticipant, SpeechSeam,
    SpeechTiming, Spoken, Voice, nearest_key,
};
pub use training_loop::{
    Applied, BlockSetup, Budget, EndReason, Halt, HaltReason, LoopEvent, Micros, RestoreReport,
    RestoredInput, ShownStep, TrainingLoop, micros, seconds,
};

use tamer_learner::{Condition, LearnerError};

/// A block of training: the practice or one condition.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Block {
    /// Practice, with the practice condition's channel; not data.
    Practice(Condition),
    /// One of the participant's conditions.
    Condition(Condition),
}

impl Block {
    /// The condition whose channel and learner the block uses.
    pub fn condition(self) -> Condition {
        match self {
            Block::Practice(c) | Block::Condition(c) => c,
        }
    }

    /// The condition as logged: `None` for practice.
    pub fn logged(self) -> Option<Condition> {
        match self {
            Block::Practice(_) => None,
            Block::Condition(c) => Some(c),
        }
    }
}

/// What the experimenter can do at any time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExperimenterCommand {
    /// Halt the simulation (training time stops counting).
    #[serde(alias = "Pause")]
    Pause,
    /// Continue after [`ExperimenterCommand::Pause`].
    #[serde(alias = "Resume")]
    Resume,
    /// End the current training now: evaluate, then the questionnaires.
    #[serde(alias = "SkipToQuestionnaire")]
    SkipToQuestionnaire,
    /// End the session.
    #[serde(alias = "Abort")]
    Abort,
}

/// What the speech path reports about an utterance (the seam to `tamer-speech`). Times
/// are on the caller's clock.
#[derive(Clone, Debug, PartialEq)]
pub enum UtteranceEvent {
    /// The microphone heard speech start at `onset`.
    SpeechStarted {
        /// Speech onset.
        onset: f64,
    },
    /// The utterance was transcribed and scored.
    Scored {
        /// What was heard.
        transcript: String,
        /// Sentiment score; clamped into [-2, 2] for the learner, logged as given.
        score: f64,
        /// Speech onset: the time the feedback is credited from.
        onset: f64,
        /// Speech end.
        end: f64,
    },
    /// The utterance gives no feedback: it held no words, or the transcriber failed on it.
    /// Ends a speaking halt like [`UtteranceEvent::Scored`] does.
    Discarded {
        /// Speech onset.
        onset: f64,
        /// Speech end.
        end: f64,
        /// Why, for the log (e.g. `no words`).
        reason: String,
    },
}

impl UtteranceEvent {
    /// The same event with every time moved by `offset` seconds.
    pub fn shifted(self, offset: f64) -> Self {
        match self {
            UtteranceEvent::SpeechStarted { onset } => UtteranceEvent::SpeechStarted {
                onset: onset + offset,
            },
            UtteranceEvent::Scored {
                transcript,
                score,
                onset,
                end,
            } => UtteranceEvent::Scored {
                transcript,
                score,
                onset: onset + offset,
                end: end + offset,
            },
            UtteranceEvent::Discarded { onset, end, reason } => UtteranceEvent::Discarded {
                onset: onset + offset,
                end: end + offset,
                reason,
            },
        }
    }
}

/// One input to a training block.
#[derive(Clone, Debug, PartialEq)]
pub enum BlockInput {
    /// A key press, by the protocol's key name.
    Key(String),
    /// The speech path's report.
    Utterance(UtteranceEvent),
    /// An experimenter command.
    Experimenter(ExperimenterCommand),
}

/// Why a block could not go on.
#[derive(Debug, thiserror::Error)]
pub enum TrainingError {
    /// The learner refused an input.
    #[error(transparent)]
    Learner(#[from] LearnerError),
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] tamer_env::EnvError),
    /// A simulated teacher or its speech broke.
    #[error("the simulated teacher: {0}")]
    Teacher(String),
    /// The block waits for an input that nothing will give.
    #[error(
        "training is halted at {at:.3} s and nothing is left to continue it (an experimenter pause without a resume?)"
    )]
    Stalled {
        /// Block time, seconds.
        at: f64,
    },
}
