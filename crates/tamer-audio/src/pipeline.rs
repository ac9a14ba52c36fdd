//! The one path every sample takes, live or recorded: interleaved input at the source's rate ->
//! mono -> 16 kHz -> level meter and segmenter (detector or push-to-talk) -> [`CaptureEvent`]s.
//!
//! [`crate::Microphone`] feeds it from the sound card's callback; [`crate::replay_wav`] feeds it
//! from a file in device-sized blocks. Time is counted in samples from the caller's start time,
//! so a recorded session replays in virtual time exactly as it would have run live.

use crate::AudioError;
use crate::level::{Level, LevelMeter};
use crate::ptt::{PushToTalk, PushToTalkConfig};
use crate::resample::StreamResampler;
use crate::vad::{VadConfig, VadEvent, VoiceActivityDetector};
use crate::wav::mix_to_mono;

/// Seconds between level-meter readings (20 per second, smooth enough for a meter bar).
pub const LEVEL_INTERVAL_S: f64 = 0.05;

/// How speech is cut into utterances.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum SegmentMode {
    /// Automatically, by the energy detector.
    Vad(VadConfig),
    /// By the participant holding a key or button ([`CapturePipeline::press`]/`release`).
    PushToTalk(PushToTalkConfig),
}

impl SegmentMode {
    /// The silence after which a finished sentence may end its turn at a pause
    /// ([`crate::TurnTaker`]): the detector's `end_turn_silence_s`, or `None` where turns
    /// always wait for the close (`end_turn_at_pause` off; push-to-talk reports no pauses).
    pub fn turn_end_silence(&self) -> Option<f64> {
        match self {
            SegmentMode::Vad(c) if c.end_turn_at_pause => Some(c.end_turn_silence_s),
            _ => None,
        }
    }
}

impl Default for SegmentMode {
    fn default() -> Self {
        SegmentMode::Vad(VadConfig::default())
    }
}

/// What the capture side reports, in time order.
#[derive(Debug)]
pub enum CaptureEvent {
    /// Speech began, or an utterance is complete.
    Speech(VadEvent),
    /// A level-meter reading, every [`LEVEL_INTERVAL_S`].
    Level(Level),
    /// The microphone stopped; nothing more will come. Only [`crate::Microphone`] sends this.
    DeviceLost(AudioError),
}

impl CaptureEvent {
    /// The speech event, if this is one (for consumers that ignore the meter).
    pub fn into_speech(self) -> Option<VadEvent> {
        match self {
            CaptureEvent::Speech(e) => Some(e),
            _ => None,
        }
    }
}

enum Segmenter {
    Vad(Box<VoiceActivityDetector>),
    PushToTalk(PushToTalk),
}

/// Mixing, resampling, metering and segmenting for one stream (see the module docs).
pub struct CapturePipeline {
    channels: u16,
    resampler: StreamResampler,
    meter: LevelMeter,
    segmenter: Segmenter,
    mono16k: Vec<f32>,
    levels: Vec<Level>,
    speech: Vec<VadEvent>,
}

impl CapturePipeline {
    /// A pipeline for interleaved audio at `input_rate` Hz with `channels` channels whose first
    /// sample is at `start_time` on the caller's clock.
    pub fn new(
        input_rate: u32,
        channels: u16,
        mode: &SegmentMode,
        start_time: f64,
    ) -> Result<Self, AudioError> {
        let segmenter = match mode {
            SegmentMode::Vad(c) => {
                Segmenter::Vad(Box::new(VoiceActivityDetector::new(c.clone(), start_time)))
            }
            SegmentMode::PushToTalk(c) => {
                Segmenter::PushToTalk(PushToTalk::new(c.clone(), start_time))
            }
        };
        Ok(Self {
            channels: channels.max(1),
            resampler: StreamResampler::new(input_rate)?,
            meter: LevelMeter::new(LEVEL_INTERVAL_S, start_time),
            segmenter,
            mono16k: Vec::new(),
            levels: Vec::new(),
            speech: Vec::new(),
        })
    }

    /// Feeds interleaved samples in [-1, 1]; appends the events they complete to `out`.
    pub fn push(&mut self, interleaved: &[f32], out: &mut Vec<CaptureEvent>) {
        let mono = mix_to_mono(interleaved, self.channels);
        self.mono16k.clear();
        self.resampler.push(&mono, &mut self.mono16k);
        self.process(out);
    }

    /// Push-to-talk press at `time` (ignored when the detector is segmenting).
    pub fn press(&mut self, time: f64, out: &mut Vec<CaptureEvent>) {
        if let Segmenter::PushToTalk(p) = &mut self.segmenter {
            p.press(time, &mut self.speech);
            out.extend(self.speech.drain(..).map(CaptureEvent::Speech));
        }
    }

    /// Push-to-talk release at `time` (ignored when the detector is segmenting).
    pub fn release(&mut self, time: f64, out: &mut Vec<CaptureEvent>) {
        if let Segmenter::PushToTalk(p) = &mut self.segmenter {
            p.release(time, &mut self.speech);
            out.extend(self.speech.drain(..).map(CaptureEvent::Speech));
        }
    }

    /// Ends the stream: flushes the resampler and closes an open utterance.
    pub fn finish(&mut self, out: &mut Vec<CaptureEvent>) {
        self.mono16k.clear();
        self.resampler.finish(&mut self.mono16k);
        self.process(out);
        match &mut self.segmenter {
            Segmenter::Vad(v) => v.finish(&mut self.speech),
            Segmenter::PushToTalk(p) => p.finish(&mut self.speech),
        }
        out.extend(self.speech.drain(..).map(CaptureEvent::Speech));
    }

    fn process(&mut self, out: &mut Vec<CaptureEvent>) {
        self.meter.push(&self.mono16k, &mut self.levels);
        match &mut self.segmenter {
            Segmenter::Vad(v) => v.push(&self.mono16k, &mut self.speech),
            Segmenter::PushToTalk(p) => p.push(&self.mono16k, &mut self.speech),
        }
        // Both lists are in time order; merge them so consumers see one timeline.
        let mut levels = self.levels.drain(..).peekable();
        let mut speech = self.speech.drain(..).peekable();
        loop {
            let take_level = match (levels.peek(), speech.peek()) {
                (Some(l), Some(s)) => l.time <= s.emitted_at(),
                (Some(_), None) => true,
                (None, Some(_)) => false,
                (None, None) => break,
            };
            if take_level {
                out.extend(levels.next().map(CaptureEvent::Level));
            } else {
                out.extend(speech.next().map(CaptureEvent::Speech));
            }
        }
    }
}
