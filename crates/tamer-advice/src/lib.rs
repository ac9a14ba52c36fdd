//! Spoken advice: "go left", "no, push right", "stop there" — which action an utterance tells
//! the agent to take, as opposed to how well it did.
//!
//! - The path: a transcript -> [`AdviceVocabulary::parse`] -> an [`Advice`] or none: the
//!   advised action (an index into the environment's action table), and whether the utterance
//!   also judges (has words beyond the advice, which the sentiment model then scores).
//! - Each environment declares what advises which of its actions in
//!   `assets/advice/<env>.json` ([`AdviceVocabulary::builtin`]): synonyms, Whisper's
//!   mishearings, phrases that judge rather than advise ("that's right", "stop that"),
//!   negators ("don't go left" advises nothing) and filler words.
//! - The reading is a small grammar over those words, not the sentence encoder: the encoder
//!   places "go left" close to "go right", while a word list tells them apart exactly and says
//!   why it decided (`examples/encoder_baseline.rs` measures both; RESULTS.md has the figures).
//!
//! ```
//! use tamer_advice::AdviceVocabulary;
//! use tamer_env::EnvKind;
//! let vocabulary = AdviceVocabulary::builtin(EnvKind::MountainCar);
//! let advice = vocabulary.parse("No, go left!").unwrap();
//! assert_eq!(vocabulary.action_name(advice.action), "push_left");
//! assert!(advice.judges); // "no" is a verdict too
//! assert_eq!(vocabulary.parse("good job"), None);
//! ```
#![warn(missing_docs)]

mod grammar;
mod labelled;
mod vocabulary;

pub use grammar::Advice;
pub use labelled::{LabelledPhrase, Score, read_labelled, score_labelled};
pub use vocabulary::{AdviceVocabulary, VocabularyError};
