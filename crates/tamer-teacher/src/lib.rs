//! Simulated teachers: an oracle per environment, knobs that model people, a verbal
//! teacher. The loop that trains a learner with them is `tamer-training`'s.

mod oracle;
mod person;
mod reaction;
mod teacher;

pub use oracle::{MountainCarOracle, MountainCarOracleConfig, Oracle, ReachOracle, oracle_for};
pub use person::{PersonModel, PersonSpec};
pub use reaction::{DelayFit, MIN_EVENTS, PracticeLog};
pub use teacher::{
    AdviceActions, BankRatingScorer, ClipFolder, Phrase, PhraseBank, SentimentScorer,
    SimulatedTeacher, Teacher, TeacherFeedback, Utterance, VerbalTeacher,
};
