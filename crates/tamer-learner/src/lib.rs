//! The learner: Deep TAMER with the paper's hypersphere noise injection and target network.
//!
//! A network H-hat learns to predict the teacher's feedback for each action from the
//! observation; the agent acts greedily on it. Feedback is credited to the state-action
//! pairs shown just before it ([`config::CreditConfig`]), stored in a buffer and replayed
//! (Deep TAMER). The paper (Section III) adds artificial states drawn around each credited
//! state (Eq. 1) whose labels mix the feedback with a target network's prediction
//! (Eq. 2-4). [`Condition::paper_learner`] gives the paper's learners and
//! [`Condition::learner_preset`] the tuned study's ([`LearnerPresets`]); every component can
//! be switched on its own in [`LearnerConfig`].

pub mod config;
pub mod equations;
mod error;
mod learner;
pub mod network;
mod process;

pub use config::{AdviceConfig, Condition, LearnerConfig, LearnerPresets};
pub use error::LearnerError;
pub use learner::{AdviceEvent, FeedbackEvent, Learner, UpdateReport};
pub use process::prepare_process_for_small_networks;
