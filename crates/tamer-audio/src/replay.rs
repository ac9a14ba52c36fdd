//! Recorded sessions in virtual time: a WAV file through the live pipeline, for headless runs.

use std::collections::VecDeque;
use std::path::Path;

use crate::pipeline::{CaptureEvent, CapturePipeline, SegmentMode};
use crate::wav::read_wav;
use crate::{AudioError, SAMPLE_RATE};

/// Block length fed to the pipeline, like a sound card's 10 ms callback.
const BLOCK_S: f64 = 0.01;

/// The events of a recorded file, produced lazily in time order (see [`replay_wav`]).
pub struct Replay {
    pipeline: CapturePipeline,
    samples: Vec<f32>,
    block: usize,
    pos: usize,
    finished: bool,
    queue: VecDeque<CaptureEvent>,
    scratch: Vec<CaptureEvent>,
}

/// Replays `path` as if it were heard live from `start_time` on (virtual seconds): the file is
/// read at its own rate and channel count and fed in 10 ms blocks through the same mixing,
/// resampling, meter and segmenter as the microphone. Each event's time
/// ([`crate::VadEvent::emitted_at`], [`crate::Level::time`]) says when it would have arrived.
///
/// Push-to-talk mode makes no utterances here (nobody presses); use [`SegmentMode::Vad`].
/// Errors (missing, corrupt, empty, not a WAV file) name the file.
pub fn replay_wav(
    path: impl AsRef<Path>,
    start_time: f64,
    mode: &SegmentMode,
) -> Result<Replay, AudioError> {
    let raw = read_wav(path.as_ref())?;
    let channels = usize::from(raw.channels.max(1));
    let frames = ((f64::from(raw.rate) * BLOCK_S).round() as usize).max(1);
    Ok(Replay {
        pipeline: CapturePipeline::new(raw.rate, raw.channels, mode, start_time)?,
        samples: raw.samples,
        block: frames * channels,
        pos: 0,
        finished: false,
        queue: VecDeque::new(),
        scratch: Vec::new(),
    })
}

/// A 16 kHz mono clip heard as a live microphone would hear it from `start_time` on (virtual
/// seconds): fed in [`BLOCK_S`] blocks, push-to-talk held for the whole clip, and the room
/// quiet after it for the detector's hangover, so the last utterance closes when it would
/// live instead of where the clip stops. Returns every event in time order.
pub fn hear_clip(samples: &[f32], start_time: f64, mode: &SegmentMode) -> Vec<CaptureEvent> {
    let rate = SAMPLE_RATE as usize;
    let mut pipeline =
        CapturePipeline::new(SAMPLE_RATE, 1, mode, start_time).expect("16 kHz mono is supported");
    let mut events = Vec::new();
    let block = (BLOCK_S * rate as f64).round() as usize;
    pipeline.press(start_time, &mut events);
    for chunk in samples.chunks(block) {
        pipeline.push(chunk, &mut events);
    }
    pipeline.release(start_time + samples.len() as f64 / rate as f64, &mut events);
    if let SegmentMode::Vad(detector) = mode {
        let frames = (detector.hangover_s / detector.frame_s).ceil() as usize + 1;
        let quiet = vec![0.0; frames * (detector.frame_s * rate as f64) as usize];
        for chunk in quiet.chunks(block) {
            pipeline.push(chunk, &mut events);
        }
    }
    pipeline.finish(&mut events);
    events
}

impl Iterator for Replay {
    type Item = CaptureEvent;

    fn next(&mut self) -> Option<CaptureEvent> {
        while self.queue.is_empty() {
            if self.pos < self.samples.len() {
                let end = (self.pos + self.block).min(self.samples.len());
                self.pipeline
                    .push(&self.samples[self.pos..end], &mut self.scratch);
                self.pos = end;
            } else if !self.finished {
                self.finished = true;
                self.pipeline.finish(&mut self.scratch);
            } else {
                return None;
            }
            self.queue.extend(self.scratch.drain(..));
        }
        self.queue.pop_front()
    }
}
