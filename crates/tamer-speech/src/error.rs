//! What can go wrong between an utterance and its feedback value.
use std::path::PathBuf;

use tamer_models::INSTALL_HINT;

/// Why speech could not be turned into feedback; each message says what to do.
#[derive(Debug, thiserror::Error)]
pub enum SpeechError {
    /// The converted Whisper model is not where the models dir says.
    #[error("no Whisper model at {}: {INSTALL_HINT}", path.display())]
    ModelMissing {
        /// Where it was looked for.
        path: PathBuf,
    },
    /// The model file differs from what `models install` recorded in the manifest.
    #[error("the Whisper model {} is damaged ({reason}): {INSTALL_HINT}", path.display())]
    ModelDamaged {
        /// The model file.
        path: PathBuf,
        /// What differs.
        reason: String,
    },
    /// whisper.cpp refused the model file.
    #[error(
        "whisper.cpp could not load {}: the file is damaged or not a whisper.cpp model ({reason}); \
         {INSTALL_HINT}\nwhisper.cpp said:\n{log}",
        path.display()
    )]
    ModelLoad {
        /// The model file.
        path: PathBuf,
        /// What was checked before whisper.cpp, or whisper-rs's error.
        reason: String,
        /// whisper.cpp's log of the attempt.
        log: String,
    },
    /// Decoding did not stop by itself (a repetition loop) and was cut off.
    #[error(
        "decoding ran away on a {seconds:.1} s utterance ({tokens} tokens, {elapsed_s:.2} s) and \
         was stopped; no feedback was taken from it (text so far: {partial:?})"
    )]
    Runaway {
        /// Length of the utterance.
        seconds: f64,
        /// Text tokens decoded before the stop.
        tokens: usize,
        /// Wall-clock time spent.
        elapsed_s: f64,
        /// What had been decoded.
        partial: String,
    },
    /// whisper.cpp failed while transcribing.
    #[error("whisper.cpp failed to transcribe: {reason}\nwhisper.cpp said:\n{log}")]
    Transcribe {
        /// whisper-rs's error: in the message, before the log, so not a `source()`.
        reason: whisper_rs::WhisperError,
        /// whisper.cpp's log of the attempt.
        log: String,
    },
    /// The sentiment scorer failed (its message names the file and the fix).
    #[error(transparent)]
    Sentiment(#[from] tamer_sentiment::SentimentError),
    /// Audio could not be read (its message names the file).
    #[error(transparent)]
    Audio(#[from] tamer_audio::AudioError),
}
