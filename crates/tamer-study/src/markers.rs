//! Event markers for a lab's other recordings (EEG, eye tracking, physiology): the session's
//! stages, episodes, feedback and speech onsets as a stream of timestamped text markers.
//!
//! The session hands each record it logs to [`marker_for`] and sends what comes back to a
//! [`MarkerSink`]; `tamer-lsl` implements the sink on Lab Streaming Layer. A marker is a
//! compact JSON object (`{"marker":"feedback","seq":41,"time":12.5,...}`) carrying the log
//! record's `seq` and session time, so a recording can be joined to the log exactly.
//!
//! Timestamps: when a sink is attached the session records `clock_offset`, the sink's clock
//! minus the session clock at that moment ([`MarkerStream`], in the provenance of
//! `session_started` or `session_resumed`). Every marker is stamped `time + clock_offset`,
//! where `time` is when the thing happened on the session clock: a speech onset is stamped
//! at the onset, not when the voice detector noticed it. With a window the session clock is
//! real time, so the stamps are the sink's own clock; a headless session runs on a virtual
//! clock, and its markers follow that timeline instead.

use crate::record::{Event, Record};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use tamer_learner::Condition;

/// Where markers go. Sending must never stop a session: an implementation reports a
/// failure as an error text, which the session writes to the diagnostics log and goes on.
pub trait MarkerSink: Send + Sync {
    /// The sink's clock, in seconds (LSL's `local_clock`).
    fn clock(&self) -> f64;
    /// Sends one marker stamped `timestamp` on [`MarkerSink::clock`]'s scale.
    fn send(&self, marker: &str, timestamp: f64) -> Result<(), String>;
    /// What the stream is, for the log.
    fn describe(&self) -> MarkerStream;
}

/// A marker stream as the log records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarkerStream {
    /// The transport, e.g. `lsl`.
    pub transport: String,
    /// The stream's name (what a recorder lists).
    pub name: String,
    /// The stream's source id, stable across restarts so a recorder reconnects to a resumed
    /// session.
    pub source_id: String,
    /// The library sending it, e.g. `liblsl 1.16 (…/liblsl.so)`.
    pub library: String,
    /// The sink's clock minus the session clock when the session attached it: a marker at
    /// session time `t` is stamped `t + clock_offset`. Filled in by the session.
    #[serde(default)]
    pub clock_offset: f64,
}

/// One marker: its text and the session time it is stamped at.
#[derive(Clone, Debug, PartialEq)]
pub struct Marker {
    /// The JSON text sent.
    pub text: String,
    /// Session time the marker stands for (a speech onset, a key press, an episode's end).
    pub time: f64,
}

/// The marker for a logged record, if it is one a recording needs: the session's start,
/// resumption and end, stage starts and ends, episode starts (an episode's first step) and
/// ends, key presses, speech onsets, scored and discarded utterances, feedback and advice
/// reaching the learner, halts, continuations and evaluations. Agent steps other than an
/// episode's first are left out (ten a second would drown the rest).
pub fn marker_for(record: &Record) -> Option<Marker> {
    let condition = |c: &Option<Condition>| c.map(Condition::id);
    let mut time = record.time;
    let (kind, fields) = match &record.event {
        Event::SessionStarted {
            participant,
            protocol,
            ..
        } => (
            "session_started",
            json!({"participant": participant, "protocol": protocol}),
        ),
        Event::SessionResumed { stage, .. } => ("session_resumed", json!({"stage": stage})),
        Event::StageStarted { stage, name } => {
            ("stage_started", json!({"stage": stage, "name": name}))
        }
        Event::StageCompleted { stage } => ("stage_completed", json!({"stage": stage})),
        Event::EnvStep {
            condition: c,
            episode,
            step: 1,
            ..
        } => (
            "episode_started",
            json!({"condition": condition(c), "episode": episode}),
        ),
        Event::EpisodeEnded {
            condition: c,
            episode,
            episode_return,
            steps,
            ..
        } => (
            "episode_ended",
            json!({"condition": condition(c), "episode": episode,
                   "return": episode_return, "steps": steps}),
        ),
        Event::Key { key } => ("key", json!({"key": key})),
        Event::SpeechStarted { onset } => {
            time = *onset;
            ("speech_onset", json!({}))
        }
        Event::UtteranceScored {
            transcript,
            score,
            onset,
            end,
            ..
        } => (
            "utterance_scored",
            json!({"transcript": transcript, "score": score, "onset": onset, "end": end}),
        ),
        Event::UtteranceDiscarded {
            onset, end, reason, ..
        } => (
            "utterance_discarded",
            json!({"reason": reason, "onset": onset, "end": end}),
        ),
        Event::Feedback {
            condition: c,
            source,
            value,
            feedback_time,
            ..
        } => (
            "feedback",
            json!({"condition": condition(c), "source": source, "value": value,
                   "feedback_time": feedback_time}),
        ),
        Event::Advice {
            condition: c,
            action_name,
            advice_time,
            ..
        } => (
            "advice",
            json!({"condition": condition(c), "action": action_name,
                   "advice_time": advice_time}),
        ),
        Event::Halted { reason, .. } => ("halted", json!({"reason": reason.id()})),
        Event::Continued { reason } => ("continued", json!({"reason": reason.id()})),
        Event::Evaluation {
            condition,
            mean_return,
            ..
        } => (
            "evaluation",
            json!({"condition": condition.id(), "mean_return": mean_return}),
        ),
        Event::SessionFinished => ("session_finished", json!({})),
        Event::SessionAborted => ("session_aborted", json!({})),
        _ => return None,
    };
    let mut object = serde_json::Map::new();
    object.insert("marker".into(), Value::from(kind));
    object.insert("seq".into(), Value::from(record.seq));
    object.insert("time".into(), Value::from(time));
    if let Value::Object(fields) = fields {
        object.extend(fields);
    }
    Some(Marker {
        text: Value::Object(object).to_string(),
        time,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::FeedbackSource;

    fn record(seq: u64, time: f64, event: Event) -> Record {
        Record {
            seq,
            time,
            wall: 0.0,
            event,
        }
    }

    fn parsed(marker: &Marker) -> Value {
        serde_json::from_str(&marker.text).expect("markers are JSON")
    }

    #[test]
    fn a_speech_onset_is_stamped_at_the_onset_not_at_detection() {
        let marker = marker_for(&record(7, 12.75, Event::SpeechStarted { onset: 12.5 }))
            .expect("onsets are markers");
        assert_eq!(marker.time, 12.5);
        assert_eq!(
            parsed(&marker),
            json!({"marker": "speech_onset", "seq": 7, "time": 12.5})
        );
    }

    #[test]
    fn feedback_carries_its_condition_source_and_value() {
        let event = Event::Feedback {
            condition: Some(Condition::NlpPauses),
            source: FeedbackSource::Speech,
            value: -1.5,
            feedback_time: 3.0,
            step: 30,
            transcript: Some("no".into()),
            credited_pairs: 10,
        };
        let marker = marker_for(&record(41, 3.5, event)).expect("feedback is a marker");
        assert_eq!(marker.time, 3.5);
        assert_eq!(
            parsed(&marker),
            json!({"marker": "feedback", "seq": 41, "time": 3.5, "condition": "nlp-pauses",
                   "source": "speech", "value": -1.5, "feedback_time": 3.0})
        );
    }

    #[test]
    fn only_an_episodes_first_step_is_a_marker() {
        let step = |step| Event::EnvStep {
            condition: None,
            episode: 2,
            step,
            observation: vec![-0.5, 0.0],
            action: 1,
            reward: -1.0,
            done: false,
        };
        let first = marker_for(&record(1, 0.1, step(1))).expect("an episode's start");
        assert_eq!(
            parsed(&first),
            json!({"marker": "episode_started", "seq": 1, "time": 0.1,
                   "condition": null, "episode": 2})
        );
        assert_eq!(marker_for(&record(2, 0.2, step(2))), None);
    }
}
