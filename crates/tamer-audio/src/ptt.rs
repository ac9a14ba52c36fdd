//! Push-to-talk: the participant holds a key or button while speaking; the press is the onset.
//!
//! Produces the same [`VadEvent`]s as the detector, so everything downstream is shared. Presses
//! and releases carry times on the caller's clock and may arrive slightly before or after the
//! audio they refer to (the GUI thread and the capture thread run apart): the last
//! [`HISTORY_S`] seconds are kept so a press can reach back into audio already received, and an
//! utterance is emitted only once the audio up to its release has arrived.

use std::collections::VecDeque;

use crate::SAMPLE_RATE;
use crate::vad::{Utterance, VadEvent};

/// Seconds of audio kept for presses that arrive after the audio they refer to (plus pre-roll).
pub const HISTORY_S: f64 = 1.0;

/// Settings of [`PushToTalk`].
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct PushToTalkConfig {
    /// Audio kept from before the press, for people who start speaking as they press.
    pub pre_roll_s: f64,
    /// A press held longer than this is released automatically (a stuck key).
    pub max_utterance_s: f64,
}

impl Default for PushToTalkConfig {
    fn default() -> Self {
        Self {
            pre_roll_s: 0.1,
            max_utterance_s: 30.0,
        }
    }
}

/// Turns press/release times and a 16 kHz stream into utterances.
pub struct PushToTalk {
    config: PushToTalkConfig,
    start_time: f64,
    samples_seen: u64,
    history: VecDeque<f32>,
    history_len: usize,
    held: Option<Held>,
}

/// A press in progress: collects samples with index in `from..until`.
struct Held {
    onset: f64,
    from: u64,
    until: Option<(u64, f64)>,
    samples: Vec<f32>,
}

impl PushToTalk {
    /// Push-to-talk over a stream whose first sample is at `start_time` on the caller's clock.
    pub fn new(config: PushToTalkConfig, start_time: f64) -> Self {
        let history_len =
            ((HISTORY_S + config.pre_roll_s.max(0.0)) * f64::from(SAMPLE_RATE)).round() as usize;
        Self {
            config,
            start_time,
            samples_seen: 0,
            history: VecDeque::with_capacity(history_len),
            history_len,
            held: None,
        }
    }

    /// Whether the button is held now.
    pub fn is_held(&self) -> bool {
        self.held.as_ref().is_some_and(|h| h.until.is_none())
    }

    /// The button went down at `time`: emits [`VadEvent::SpeechStarted`] at once. A second press
    /// while held is ignored.
    pub fn press(&mut self, time: f64, events: &mut Vec<VadEvent>) {
        if self.held.is_some() {
            return;
        }
        let from = self.index(time - self.config.pre_roll_s);
        let history_from = self.samples_seen - self.history.len() as u64;
        let from = from.max(history_from);
        let samples = self
            .history
            .iter()
            .skip(from.saturating_sub(history_from) as usize)
            .copied()
            .collect();
        self.held = Some(Held {
            onset: time,
            from,
            until: None,
            samples,
        });
        events.push(VadEvent::SpeechStarted {
            onset: time,
            detected_at: time,
        });
    }

    /// The button came up at `time`; the utterance follows once audio up to `time` has arrived.
    pub fn release(&mut self, time: f64, events: &mut Vec<VadEvent>) {
        let until = self.index(time);
        if let Some(held) = &mut self.held
            && held.until.is_none()
        {
            held.until = Some((until.max(held.from), time.max(held.onset)));
        }
        self.try_complete(events);
    }

    /// Feeds 16 kHz mono samples; appends an utterance when they complete one.
    pub fn push(&mut self, samples: &[f32], events: &mut Vec<VadEvent>) {
        let n0 = self.samples_seen;
        let n1 = n0 + samples.len() as u64;
        if let Some(held) = &mut self.held {
            let hi = held.until.map_or(n1, |(until, _)| until.min(n1));
            let lo = held.from.max(n0);
            if lo < hi {
                held.samples
                    .extend_from_slice(&samples[(lo - n0) as usize..(hi - n0) as usize]);
            }
        }
        self.samples_seen = n1;
        self.history.extend(samples.iter().copied());
        let excess = self.history.len().saturating_sub(self.history_len);
        self.history.drain(..excess);
        // A stuck key: release automatically at the longest allowed utterance.
        let max_len = (self.config.max_utterance_s * f64::from(SAMPLE_RATE)).round() as u64;
        if let Some(held) = &mut self.held
            && held.until.is_none()
            && n1 >= held.from + max_len
        {
            let until = held.from + max_len;
            held.until = Some((
                until,
                self.start_time + until as f64 / f64::from(SAMPLE_RATE),
            ));
        }
        self.try_complete(events);
    }

    /// Ends the stream: a press still held is released at the last sample received.
    pub fn finish(&mut self, events: &mut Vec<VadEvent>) {
        let now = self.start_time + self.samples_seen as f64 / f64::from(SAMPLE_RATE);
        if let Some(held) = &mut self.held {
            let (until, end) = held.until.unwrap_or((self.samples_seen, now));
            held.until = Some((until.min(self.samples_seen), end.min(now)));
        }
        self.try_complete(events);
    }

    fn index(&self, time: f64) -> u64 {
        ((time - self.start_time) * f64::from(SAMPLE_RATE))
            .round()
            .max(0.0) as u64
    }

    fn try_complete(&mut self, events: &mut Vec<VadEvent>) {
        let Some(Held {
            until: Some((until, end)),
            ..
        }) = self.held
        else {
            return;
        };
        if self.samples_seen < until {
            return;
        }
        let mut held = self.held.take().expect("checked above");
        held.samples.truncate((until - held.from) as usize);
        let arrived = self.start_time + self.samples_seen as f64 / f64::from(SAMPLE_RATE);
        events.push(VadEvent::Utterance(Utterance {
            samples: held.samples,
            start: self.start_time + held.from as f64 / f64::from(SAMPLE_RATE),
            onset: held.onset,
            end,
            emitted_at: arrived.max(end),
            pause: None,
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(n: usize) -> Vec<f32> {
        (0..n).map(|i| i as f32).collect()
    }

    /// Press at 10.5 s, release at 11.0 s over a stream starting at 10.0 s: SpeechStarted at
    /// once; the utterance holds samples 6400..16000 (pre-roll 0.1 s = 1600 samples) and is
    /// emitted when the audio reaches 11.0 s.
    #[test]
    fn press_and_release_cut_the_right_samples() {
        let audio = ramp(32_000);
        let mut ptt = PushToTalk::new(PushToTalkConfig::default(), 10.0);
        let mut events = Vec::new();
        ptt.push(&audio[..4_000], &mut events);
        ptt.press(10.5, &mut events);
        assert_eq!(
            events,
            vec![VadEvent::SpeechStarted {
                onset: 10.5,
                detected_at: 10.5
            }]
        );
        assert!(ptt.is_held());
        ptt.push(&audio[4_000..12_000], &mut events);
        ptt.release(11.0, &mut events);
        assert_eq!(events.len(), 1, "audio has not reached the release yet");
        ptt.push(&audio[12_000..20_000], &mut events);
        assert_eq!(events.len(), 2);
        let VadEvent::Utterance(u) = &events[1] else {
            panic!("{:?}", events[1])
        };
        assert_eq!(u.samples.len(), 9_600);
        assert_eq!(u.samples[0], 6_400.0);
        assert_eq!(*u.samples.last().unwrap(), 15_999.0);
        assert!((u.start - 10.4).abs() < 1e-9);
        assert_eq!((u.onset, u.end), (10.5, 11.0));
        assert!((u.emitted_at - 11.25).abs() < 1e-9);
    }

    /// A press that arrives after its audio (the capture thread ran ahead) still gets that audio.
    #[test]
    fn late_press_reaches_back_into_history() {
        let audio = ramp(16_000);
        let mut ptt = PushToTalk::new(PushToTalkConfig::default(), 0.0);
        let mut events = Vec::new();
        ptt.push(&audio, &mut events);
        ptt.press(0.5, &mut events);
        ptt.release(0.75, &mut events);
        let VadEvent::Utterance(u) = &events[1] else {
            panic!("{events:?}")
        };
        assert_eq!(u.samples.len(), 5_600);
        assert_eq!(u.samples[0], 6_400.0);
    }

    /// A key held past max_utterance_s is released there.
    #[test]
    fn stuck_key_is_released_at_the_maximum() {
        let config = PushToTalkConfig {
            pre_roll_s: 0.0,
            max_utterance_s: 1.0,
        };
        let mut ptt = PushToTalk::new(config, 0.0);
        let mut events = Vec::new();
        ptt.press(0.0, &mut events);
        ptt.push(&ramp(40_000), &mut events);
        let VadEvent::Utterance(u) = &events[1] else {
            panic!("{events:?}")
        };
        assert_eq!(u.samples.len(), 16_000);
        assert_eq!(u.end, 1.0);
        assert!(!ptt.is_held());
    }
}
