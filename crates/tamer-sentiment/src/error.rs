//! What can go wrong when loading, training or running the sentiment scorer.
use std::path::PathBuf;

use tamer_models::INSTALL_HINT;

/// Errors of this crate. Each names the file involved and, where the user can fix it, how.
#[derive(Debug, thiserror::Error)]
pub enum SentimentError {
    /// A model file the scorer needs is not there.
    #[error("sentiment model file {} is missing: {INSTALL_HINT}", path.display())]
    ModelMissing {
        /// The file that was looked for.
        path: PathBuf,
    },
    /// A model file exists but cannot be read or makes no sense.
    #[error("sentiment model file {} is unreadable or corrupt ({reason}): {INSTALL_HINT}", path.display())]
    ModelCorrupt {
        /// The offending file.
        path: PathBuf,
        /// What was wrong with it.
        reason: String,
    },
    /// The trained head file is unreadable or inconsistent.
    #[error("sentiment head {} is invalid ({reason}); retrain it with `tamer-lab models train-sentiment`", path.display())]
    HeadInvalid {
        /// The head file (or `<bundled>` for the head compiled into the binary).
        path: PathBuf,
        /// What was wrong with it.
        reason: String,
    },
    /// The head was trained on another encoder than the one being loaded.
    #[error(
        "sentiment head {} was trained for encoder {expected} but the encoder in {} is {found}; \
         {INSTALL_HINT}, or retrain the head with `tamer-lab models train-sentiment`",
        head.display(), encoder_dir.display()
    )]
    HeadMismatch {
        /// The head file.
        head: PathBuf,
        /// The encoder directory.
        encoder_dir: PathBuf,
        /// The encoder identity the head records.
        expected: String,
        /// The identity of the encoder found.
        found: String,
    },
    /// A training data file is malformed.
    #[error("{}:{line}: {reason}", path.display())]
    Data {
        /// The data file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What was wrong on that line.
        reason: String,
    },
    /// Reading or writing a file failed.
    #[error("{}", path.display())]
    Io {
        /// The file involved.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The tokenizer refused a text.
    #[error("tokenizing {text:?} failed: {reason}")]
    Tokenize {
        /// The text.
        text: String,
        /// The tokenizer's message.
        reason: String,
    },
    /// A tensor operation failed while running the encoder.
    #[error("running the sentence encoder failed")]
    Candle(#[from] candle_core::Error),
    /// The encoder's thread pool could not start.
    #[error("cannot start {threads} sentiment encoder threads: {reason}")]
    Threads {
        /// The number asked for.
        threads: usize,
        /// The thread pool's message.
        reason: String,
    },
    /// The training inputs cannot produce a head (too few sentences, singular system, ...).
    #[error("cannot train the sentiment head: {0}")]
    Training(String),
}

/// Result alias for this crate.
pub type Result<T, E = SentimentError> = std::result::Result<T, E>;

/// Wraps an I/O error with the path it concerns.
pub(crate) fn io_error(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> SentimentError {
    let path = path.into();
    move |source| SentimentError::Io { path, source }
}
