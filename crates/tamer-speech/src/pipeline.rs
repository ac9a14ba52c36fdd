//! Utterance -> transcript -> score -> spoken-feedback record.
//!
//! One hop of the data's way through: the audio crate cuts speech into [`Utterance`]s with
//! onset and end times on the caller's clock; this turns each into a [`SpokenFeedback`] whose
//! value is the sentiment score and whose time is the onset (what the teacher was reacting to,
//! per the paper), or into nothing when the clip held no words.
use std::time::Instant;

use serde::{Deserialize, Serialize};
use tamer_audio::Utterance;
use tamer_models::ModelsDir;
use tamer_sentiment::SentimentScorer;

use crate::SpeechError;
use crate::transcriber::{Transcriber, TranscriberConfig};

/// One piece of spoken feedback, for the learner and the study log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpokenFeedback {
    /// What the teacher said (Whisper's non-speech annotations removed).
    pub transcript: String,
    /// The feedback value on [-2, 2].
    pub score: f64,
    /// When speech began, seconds on the caller's clock: the feedback event's time.
    pub onset: f64,
    /// When speech ended, seconds on the caller's clock.
    pub end: f64,
    /// Wall-clock seconds from receiving the finished utterance to having its value
    /// (transcription + scoring).
    pub latency: f64,
    /// Of which transcription.
    pub transcribe_s: f64,
    /// Of which scoring.
    pub score_s: f64,
}

impl SpokenFeedback {
    /// The time the learner credits this feedback to (the speech onset).
    pub fn time(&self) -> f64 {
        self.onset
    }
}

/// The warm transcriber and scorer, kept together so each utterance pays only for inference.
#[derive(Debug)]
pub struct SpeechPipeline {
    transcriber: Transcriber,
    scorer: SentimentScorer,
}

impl SpeechPipeline {
    /// Joins a loaded transcriber and scorer.
    pub fn new(transcriber: Transcriber, scorer: SentimentScorer) -> Self {
        Self {
            transcriber,
            scorer,
        }
    }

    /// Loads the installed models: Whisper, and the sentiment scorer of
    /// [`SentimentScorer::installed`] (the lab's own model if it has one, else the installed
    /// encoder with the bundled head), each checked against the manifest.
    pub fn installed(models: &ModelsDir, config: TranscriberConfig) -> Result<Self, SpeechError> {
        let transcriber = Transcriber::installed(models, config)?;
        let scorer = SentimentScorer::installed(models)?;
        Ok(Self::new(transcriber, scorer))
    }

    /// The transcriber, to change its settings or transcribe without scoring.
    pub fn transcriber_mut(&mut self) -> &mut Transcriber {
        &mut self.transcriber
    }

    /// The scorer.
    pub fn scorer(&self) -> &SentimentScorer {
        &self.scorer
    }

    /// Turns a finished utterance into feedback; `None` when it held no words (noise, a
    /// cough, silence that got past the detector, or text Whisper made up for them: see
    /// [`crate::Hallucination`]).
    pub fn feedback(
        &mut self,
        utterance: &Utterance,
    ) -> Result<Option<SpokenFeedback>, SpeechError> {
        self.feedback_for(&utterance.samples, utterance.onset, utterance.end)
    }

    /// [`SpeechPipeline::feedback`] for raw 16 kHz samples with their onset and end times.
    pub fn feedback_for(
        &mut self,
        samples: &[f32],
        onset: f64,
        end: f64,
    ) -> Result<Option<SpokenFeedback>, SpeechError> {
        let started = Instant::now();
        let transcript = self.transcriber.transcribe(samples)?;
        let transcribed = Instant::now();
        let words = transcript.heard_words();
        if words.is_empty() || !self.scorer.has_words(&words)? {
            return Ok(None);
        }
        let score = self.scorer.score(&words)?;
        let done = Instant::now();
        Ok(Some(SpokenFeedback {
            transcript: words,
            score,
            onset,
            end,
            latency: (done - started).as_secs_f64(),
            transcribe_s: (transcribed - started).as_secs_f64(),
            score_s: (done - transcribed).as_secs_f64(),
        }))
    }
}
