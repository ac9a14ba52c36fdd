//! Recorded speech as the study hears it: a recording through the capture pipeline (the
//! voice detector, or push-to-talk), then Whisper and the sentiment model. Headless
//! scripts play their WAV files this way, and [`RecordedSpeech`] lets a simulated speaker
//! say the phrase bank's phrases from their recordings.

use crate::session::UtteranceEvent;
use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex};
use tamer_audio::{AtPause, Audio16k, CaptureEvent, SegmentMode, Utterance, VadEvent};
use tamer_speech::{SpeechPipeline, ends_a_sentence};
use tamer_teacher::{PhraseBank, Utterance as Phrase};
use tamer_training::{Micros, SpeechSeam, Spoken, micros};

/// What the speech path made of an utterance: its transcript and score, or `None` when it
/// held no words.
pub(crate) type HeardText = Option<(String, f64)>;

/// Each utterance's [`HeardText`] by its samples ([`samples_key`]).
pub(crate) type HeardCache = HashMap<u64, HeardText>;

/// What the capture pipeline reports of a recording.
pub(crate) enum Heard {
    /// The detector is sure speech started at this onset.
    Started(f64),
    /// The detector closed an utterance; with what the speech path made of it at the pause
    /// it closed at, if it transcribed it there.
    Closed(Utterance, Option<HeardText>),
}

/// Runs a recording through the capture pipeline as if heard from `start` on
/// ([`tamer_audio::hear_clip`]: the room is quiet after it for the detector's hangover),
/// and returns what it reports when: the speech onset as soon as the detector is sure, and
/// each finished utterance when the detector closes it, or, where `transcribe` makes a
/// finished sentence of the utterance as it stood at a pause, `scoring_seconds` after that
/// pause or once the detector's `end_turn_silence_s` has passed, whichever is later
/// ([`tamer_audio::take_turns`]). With push-to-talk the participant holds the key for
/// the whole recording.
pub(crate) fn capture(
    audio: &Audio16k,
    start: f64,
    mode: &SegmentMode,
    scoring_seconds: f64,
    mut transcribe: impl FnMut(&Utterance) -> Result<HeardText, String>,
) -> Vec<(f64, Heard)> {
    let events = tamer_audio::hear_clip(&audio.samples, start, mode);
    // A failure at a pause is retried, and reported, at the close.
    let at_pause = |paused: &Utterance| {
        let heard = transcribe(paused).ok()?;
        let finished = heard
            .as_ref()
            .is_some_and(|(text, _)| ends_a_sentence(text));
        Some(AtPause {
            value: heard,
            ends_turn_after: finished.then_some(scoring_seconds),
        })
    };
    tamer_audio::take_turns(events, mode.turn_end_silence(), at_pause)
        .into_iter()
        .filter_map(|t| match t.event {
            CaptureEvent::Speech(VadEvent::SpeechStarted { onset, detected_at }) => {
                Some((detected_at, Heard::Started(onset)))
            }
            CaptureEvent::Speech(VadEvent::Utterance(u)) => {
                Some((u.emitted_at, Heard::Closed(u, t.at_pause)))
            }
            // A pause changes when a value is ready, not what it is
            // (`Utterance::value_ready_at`), and where a turn ends (above).
            _ => None,
        })
        .collect()
}

/// Identifies an utterance by its samples (for reusing its transcript).
pub(crate) fn samples_key(samples: &[f32]) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    samples.len().hash(&mut h);
    for x in samples {
        x.to_bits().hash(&mut h);
    }
    h.finish()
}

/// Why an utterance that held no words gave no feedback (the reason logged for it).
pub const NO_WORDS: &str = "no words";

/// What the session hears of an utterance the speech pipeline handled: its transcript and
/// score, or, when it held no words or the pipeline failed on it (`Err` carries the
/// message), a discarded utterance whose logged reason says why. A failure on one
/// utterance never ends a session: the participant goes on, and the log keeps the reason.
/// The study window, headless scripts and recorded simulated speech all map results here.
pub fn utterance_event(
    result: Result<Option<(String, f64)>, String>,
    onset: f64,
    end: f64,
) -> UtteranceEvent {
    match result {
        Ok(Some((transcript, score))) => UtteranceEvent::Scored {
            transcript,
            score,
            onset,
            end,
        },
        Ok(None) => UtteranceEvent::Discarded {
            onset,
            end,
            reason: NO_WORDS.into(),
        },
        Err(reason) => UtteranceEvent::Discarded { onset, end, reason },
    }
}

/// A simulated speaker's phrases, played from the bank's recordings through the capture
/// pipeline, Whisper and the sentiment model. Shared by every worker of a sweep; each
/// distinct utterance is transcribed once (greedy Whisper and the scorer are
/// deterministic).
#[derive(Clone)]
pub struct RecordedSpeech {
    pipeline: Arc<Mutex<SpeechPipeline>>,
    clips: Arc<HashMap<String, Audio16k>>,
    heard: Arc<Mutex<HeardCache>>,
    /// Silence before the speech in each clip, seconds.
    lead: f64,
    mode: SegmentMode,
    scoring_seconds: f64,
}

impl RecordedSpeech {
    /// Loads the recording of every phrase of `bank` from `dir` (the bank says how far
    /// into its clip each phrase's speech starts). Transcribing and scoring take
    /// `scoring_seconds`, begun at the pause that ended the utterance (so a score arrives at
    /// the close or that long after the pause, whichever is later).
    pub fn load(
        bank: &PhraseBank,
        dir: &Path,
        pipeline: SpeechPipeline,
        mode: SegmentMode,
        scoring_seconds: f64,
    ) -> Result<Self, String> {
        let no_clips = || "the phrase bank has no recordings: run scripts/make-phrase-clips.sh";
        let lead = bank.clips().ok_or_else(no_clips)?.speech_starts_at;
        let mut clips = HashMap::new();
        for phrase in bank.phrases() {
            let Some(file) = &phrase.clip else {
                return Err(format!(
                    "the phrase \"{}\" has no recording: run scripts/make-phrase-clips.sh",
                    phrase.text
                ));
            };
            let path = dir.join(file);
            let audio = tamer_audio::load_wav(&path).map_err(|e| crate::error_text(&e))?;
            clips.insert(phrase.text.clone(), audio);
        }
        Ok(Self {
            pipeline: Arc::new(Mutex::new(pipeline)),
            clips: Arc::new(clips),
            heard: Arc::new(Mutex::new(HashMap::new())),
            lead,
            mode,
            scoring_seconds,
        })
    }

    /// Transcribes and scores what the speech path hears of an utterance (at a pause or
    /// its close), once per distinct utterance.
    fn transcribe(&self, u: &Utterance) -> Result<HeardText, String> {
        let key = samples_key(u.heard_samples());
        let known = self.heard.lock().expect("not poisoned").get(&key).cloned();
        if let Some(known) = known {
            return Ok(known);
        }
        let heard = u.heard_samples();
        let result = (self.pipeline.lock().expect("not poisoned"))
            .feedback_for(heard, u.onset, u.end)
            .map(|f| f.map(|f| (f.transcript, f.score)))
            .map_err(|e| crate::error_text(&e));
        if let Ok(known) = &result {
            let mut cache = self.heard.lock().expect("not poisoned");
            cache.insert(key, known.clone());
        }
        result
    }
}

impl SpeechSeam for RecordedSpeech {
    fn speak(&mut self, phrase: &Phrase, _rating: i8) -> Result<Spoken, String> {
        let audio = self
            .clips
            .get(&phrase.text)
            .ok_or_else(|| format!("no recording of \"{}\"", phrase.text))?;
        let start = phrase.onset - self.lead;
        let mut inputs: Vec<(Micros, UtteranceEvent)> = Vec::new();
        let heard = capture(audio, start, &self.mode, self.scoring_seconds, |u| {
            self.transcribe(u)
        });
        for (at, heard) in heard {
            match heard {
                Heard::Started(onset) => {
                    inputs.push((micros(at), UtteranceEvent::SpeechStarted { onset }));
                }
                Heard::Closed(u, at_pause) => {
                    let ready = u.value_ready_at(self.scoring_seconds);
                    let heard = at_pause.map_or_else(|| self.transcribe(&u), Ok);
                    let event = utterance_event(heard, u.onset, u.end);
                    inputs.push((micros(ready), event));
                }
            }
        }
        Ok(Spoken {
            end: micros(phrase.end),
            inputs,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_pipeline_result_becomes_one_event_and_failures_are_discarded_with_their_reason() {
        let scored = utterance_event(Ok(Some(("good job".into(), 1.5))), 1.0, 2.0);
        assert_eq!(
            scored,
            UtteranceEvent::Scored {
                transcript: "good job".into(),
                score: 1.5,
                onset: 1.0,
                end: 2.0
            }
        );
        let silent = utterance_event(Ok(None), 3.0, 3.5);
        assert_eq!(
            silent,
            UtteranceEvent::Discarded {
                onset: 3.0,
                end: 3.5,
                reason: NO_WORDS.into()
            }
        );
        let failed = utterance_event(Err("whisper.cpp failed".into()), 4.0, 5.0);
        assert_eq!(
            failed,
            UtteranceEvent::Discarded {
                onset: 4.0,
                end: 5.0,
                reason: "whisper.cpp failed".into()
            }
        );
    }
}
