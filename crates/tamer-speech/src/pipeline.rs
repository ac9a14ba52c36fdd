//! Utterance -> transcript -> score -> spoken-feedback record.
//!
//! One hop of the data's way through: the audio crate cuts speech into [`Utterance`]s with
//! onset and end times on the caller's clock; this turns each into a [`SpokenFeedback`] whose
//! value is the sentiment score and whose time is the onset (what the teacher was reacting to,
//! per the paper), or into nothing when the clip held no words.
//!
//! Transcription can start early: [`SpeechPipeline::speculate`] takes the utterance as it stood
//! at a pause ([`tamer_audio::VadEvent::Paused`]), and when the detector closes the utterance
//! with that same pause, [`SpeechPipeline::feedback`] returns the value already computed. Both
//! transcribe [`Utterance::heard_samples`], so the value is the same either way; only when it
//! is ready differs.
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
    /// Wall-clock seconds transcription and scoring took (begun at the pause when the value
    /// was speculated, else when the utterance was closed).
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

    /// Whether the transcript is a finished sentence, so that a turn may end at the pause
    /// it was heard at ([`tamer_audio::TurnTaker`]) instead of after the hangover.
    pub fn ends_turn(&self) -> bool {
        ends_a_sentence(&self.transcript)
    }
}

/// Words after which a speaker is not done ("go to the", "left and", "not" of "not good"),
/// whatever Whisper's punctuation says: it ends a clip cut at a breath with a full stop too.
const UNFINISHED_ENDINGS: [&str; 22] = [
    "and", "but", "or", "so", "then", "to", "the", "a", "an", "of", "with", "if", "because", "um",
    "uh", "not", "never", "very", "too", "really", "don't", "that's",
];

/// A transcript that ends with `.`, `!` or `?` (not an ellipsis, Whisper's mark for speech
/// trailing off) and whose last word does not leave the sentence open.
pub fn ends_a_sentence(transcript: &str) -> bool {
    let text = transcript.trim_end();
    let finished = text.ends_with(['.', '!', '?']) && !text.ends_with("..") && !text.ends_with('…');
    let last = (text.split_whitespace().last().unwrap_or(""))
        .trim_matches(|c: char| !c.is_alphanumeric())
        .to_lowercase();
    finished && !last.is_empty() && !UNFINISHED_ENDINGS.contains(&last.as_str())
}

/// The warm transcriber and scorer, kept together so each utterance pays only for inference.
#[derive(Debug)]
pub struct SpeechPipeline {
    transcriber: Transcriber,
    scorer: SentimentScorer,
    speculation: Option<Speculation>,
}

/// A value computed at a pause, kept until the utterance it belongs to closes.
#[derive(Debug)]
struct Speculation {
    onset: f64,
    heard: usize,
    feedback: Option<SpokenFeedback>,
}

impl SpeechPipeline {
    /// Joins a loaded transcriber and scorer.
    pub fn new(transcriber: Transcriber, scorer: SentimentScorer) -> Self {
        Self {
            transcriber,
            scorer,
            speculation: None,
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
    /// [`crate::Hallucination`]). Returns the speculated value when [`Self::speculate`] was
    /// given this utterance at the pause it closed with.
    pub fn feedback(
        &mut self,
        utterance: &Utterance,
    ) -> Result<Option<SpokenFeedback>, SpeechError> {
        let heard = utterance.heard_samples();
        if let Some(done) = self.speculation.take()
            && done.onset == utterance.onset
            && done.heard == heard.len()
        {
            return Ok(done.feedback);
        }
        self.feedback_for(heard, utterance.onset, utterance.end)
    }

    /// Transcribes and scores `paused` (an utterance as it stood at a pause) ahead of its
    /// close, replacing any earlier speculation, and returns the value kept for the close.
    /// On an error nothing is kept, and the close tries again.
    pub fn speculate(&mut self, paused: &Utterance) -> Result<Option<SpokenFeedback>, SpeechError> {
        self.speculation = None;
        let heard = paused.heard_samples();
        let feedback = self.feedback_for(heard, paused.onset, paused.end)?;
        self.speculation = Some(Speculation {
            onset: paused.onset,
            heard: heard.len(),
            feedback: feedback.clone(),
        });
        Ok(feedback)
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

#[cfg(test)]
mod tests {
    use super::ends_a_sentence;

    #[test]
    fn a_sentence_ends_with_its_mark_unless_it_trails_off_or_hangs_on_a_word() {
        for done in [
            "Good job.",
            "Go left!",
            "Is that right?",
            "No. Go left.",
            "Perfect. ",
        ] {
            assert!(ends_a_sentence(done), "{done}");
        }
        for open in [
            "Good job",
            "Go left...",
            "Go left\u{2026}",
            "Go to the.",
            "Left and.",
            "Um.",
            "Not.",
            "That's.",
            "",
            ".",
        ] {
            assert!(!ends_a_sentence(open), "{open}");
        }
    }
}
