//! Spoken feedback: a finished utterance in, a transcript and a value on [-2, 2] out.
//!
//! - [`Transcriber`]: Whisper tiny.en (converted by `tamer-lab models install`) through
//!   whisper.cpp, loaded once and kept warm; greedy English decoding with a fixed reduced
//!   encoder context for speed and a guard against runaway decoding.
//! - [`SpeechPipeline`]: [`tamer_audio::Utterance`] -> [`Transcript`] -> sentiment score ->
//!   [`SpokenFeedback`] `{transcript, score, onset, end, latency}`. Clips without words give no
//!   feedback. The study engine makes the learner's feedback event from it (time = onset).
//! - [`wer`]: word error rate after normalising case and punctuation, for the benchmarks.
#[cfg(unix)]
pub mod blas_threads;
mod error;
mod pipeline;
mod transcriber;
pub mod wer;
mod whisper_log;

pub use error::SpeechError;
pub use pipeline::{SpeechPipeline, SpokenFeedback, ends_a_sentence};
pub use transcriber::{
    AudioContext, FEEDBACK_PROMPT, FULL_AUDIO_CTX, Hallucination, SAMPLE_RATE, Transcriber,
    TranscriberConfig, Transcript, spoken_words,
};
pub use whisper_log::ECHO_ENV_VAR as WHISPER_LOG_ENV_VAR;
