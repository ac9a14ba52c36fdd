//! Simulated teachers: an oracle per environment, knobs that model people, a verbal
//! teacher, and the loop that trains a learner with them on a virtual clock.

mod oracle;
mod person;
mod reaction;
pub mod simulation;
mod teacher;

pub use oracle::{MountainCarOracle, MountainCarOracleConfig, Oracle, ReachOracle};
pub use person::PersonModel;
pub use reaction::{DelayFit, MIN_EVENTS, PracticeLog};
pub use teacher::{
    BankRatingScorer, Phrase, PhraseBank, SentimentScorer, SimulatedTeacher, Teacher,
    TeacherFeedback, Utterance, VerbalTeacher,
};
