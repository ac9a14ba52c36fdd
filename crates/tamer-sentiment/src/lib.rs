//! Spoken feedback to a number: the paper's language model (Section III-a).
//!
//! The paper extends DistilBERT by replacing its final softmax classifier with a linear layer
//! trained on SST sentiment labels mapped to [-2, 2]. Here:
//!
//! - [`Encoder`] loads a frozen transformer checkpoint from a directory, `model_type`
//!   `"distilbert"` (the paper's) or `"bert"` (all-MiniLM-L6-v2, what `tamer-lab models
//!   install` provides, since no registry ships DistilBERT), and pools its token vectors.
//! - [`SentimentHead`] is the trained linear layer, stored as JSON with the identity of the
//!   encoder it fits (see [`head`] for the format).
//! - [`train()`] fits the head in closed form (weighted ridge) on human-rated sentences and the
//!   project's own teacher phrases, and measures it on a seeded held-out split.
//! - [`SentimentScorer`] puts the two together: `score("good job") -> 1.6`.
pub mod data;
pub mod encoder;
mod error;
pub mod head;
pub mod language;
pub mod metrics;
pub mod ridge;
mod scorer;
pub mod train;

pub use encoder::{Encoder, EncoderIdentity, Pooling};
pub use error::{Result, SentimentError};
pub use head::SentimentHead;
pub use scorer::SentimentScorer;
pub use train::{TrainConfig, train};
