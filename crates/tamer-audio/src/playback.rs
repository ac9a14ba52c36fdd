//! Playing recorded utterances back through a speaker: the replay viewer lets the
//! experimenter hear what the participant said, when they said it.
//!
//! A [`Speaker`] owns one cpal output stream on a thread of its own (a cpal stream must stay
//! on the thread that made it). [`Speaker::play`] replaces whatever is playing with a clip;
//! the device callback takes samples from a shared queue and plays silence when it is empty.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use cpal::traits::{DeviceTrait, StreamTrait};
use crossbeam_channel::bounded;

use crate::SAMPLE_RATE;
use crate::devices::{self, Direction};
use crate::resample::StreamResampler;
use crate::{Audio16k, AudioError};

/// Samples waiting to be played, mono at the device's rate.
type Queue = Arc<Mutex<VecDeque<f32>>>;

/// A speaker that plays one clip at a time; dropping it closes the device.
pub struct Speaker {
    queue: Queue,
    name: String,
    rate: u32,
    stop: crossbeam_channel::Sender<()>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Speaker {
    /// Opens `device` (an [`OutputDevice::id`]), or the default output device.
    pub fn open(device: Option<&str>) -> Result<Self, AudioError> {
        let queue: Queue = Arc::default();
        let (ready_tx, ready) = bounded(1);
        let (stop, stopped) = bounded(1);
        let wanted = device.map(str::to_owned);
        let shared = Arc::clone(&queue);
        let thread = std::thread::Builder::new()
            .name("tamer-speaker".into())
            .spawn(move || match open_stream(wanted.as_deref(), shared) {
                Ok((stream, name, rate)) => {
                    let _ = ready_tx.send(Ok((name, rate)));
                    let _ = stopped.recv();
                    drop(stream);
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                }
            })
            .map_err(|e| no_output(format!("starting the playback thread: {e}")))?;
        let opened = ready
            .recv_timeout(Duration::from_secs(5))
            .map_err(|_| no_output("the output device did not start within 5 s"))?;
        let (name, rate) = match opened {
            Ok(opened) => opened,
            Err(e) => {
                let _ = thread.join();
                return Err(e);
            }
        };
        // A rate the resampler cannot reach is refused here, not at the first clip.
        StreamResampler::between(SAMPLE_RATE, rate)
            .map_err(|e| no_output(format!("output device '{name}': {e}")))?;
        Ok(Self {
            queue,
            name,
            rate,
            stop,
            thread: Some(thread),
        })
    }

    /// Plays `audio` now, cutting off whatever was playing.
    pub fn play(&self, audio: &Audio16k) {
        let samples = to_device_rate(&audio.samples, self.rate)
            .expect("the device's rate was checked when it opened");
        let mut queue = self.queue.lock().expect("the playback queue");
        queue.clear();
        queue.extend(samples);
    }

    /// Stops playing.
    pub fn stop(&self) {
        self.queue.lock().expect("the playback queue").clear();
    }

    /// Whether a clip is still playing.
    pub fn is_playing(&self) -> bool {
        !self.queue.lock().expect("the playback queue").is_empty()
    }

    /// The device's name.
    pub fn device_name(&self) -> &str {
        &self.name
    }
}

impl Drop for Speaker {
    fn drop(&mut self) {
        let _ = self.stop.send(());
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Opens the device and starts its stream, which plays from `queue`. Prefers 16 kHz, the
/// recordings' own rate, where the device offers it.
fn open_stream(
    wanted: Option<&str>,
    queue: Queue,
) -> Result<(cpal::Stream, String, u32), AudioError> {
    let device = devices::find(Direction::Output, wanted)?;
    let name = device.to_string();
    let fail = |e: &dyn std::fmt::Display| no_output(format!("output device '{name}': {e}"));
    let supported = device
        .supported_output_configs()
        .map_err(|e| fail(&e))?
        .filter(|c| {
            matches!(
                c.sample_format(),
                cpal::SampleFormat::F32 | cpal::SampleFormat::I16
            )
        })
        .find_map(|c| c.try_with_sample_rate(SAMPLE_RATE));
    let supported = match supported {
        Some(config) => config,
        None => device.default_output_config().map_err(|e| fail(&e))?,
    };
    let config = supported.config();
    let channels = usize::from(config.channels);
    let on_error = |e: cpal::Error| tracing::warn!("speaker: {e}");
    let next = move || queue.lock().ok().and_then(|mut q| q.pop_front());
    let stream = match supported.sample_format() {
        cpal::SampleFormat::F32 => device.build_output_stream(
            config,
            move |data: &mut [f32], _: &cpal::OutputCallbackInfo| {
                for frame in data.chunks_mut(channels) {
                    frame.fill(next().unwrap_or(0.0));
                }
            },
            on_error,
            None,
        ),
        cpal::SampleFormat::I16 => device.build_output_stream(
            config,
            move |data: &mut [i16], _: &cpal::OutputCallbackInfo| {
                for frame in data.chunks_mut(channels) {
                    let v = next().unwrap_or(0.0).clamp(-1.0, 1.0);
                    frame.fill((v * f32::from(i16::MAX)) as i16);
                }
            },
            on_error,
            None,
        ),
        other => {
            return Err(fail(&format!(
                "plays {other} samples only; set it to 16-bit or 32-bit float"
            )));
        }
    }
    .map_err(|e| fail(&e))?;
    stream.play().map_err(|e| fail(&e))?;
    Ok((stream, name, config.sample_rate))
}

fn no_output(reason: impl std::fmt::Display) -> AudioError {
    Direction::Output.missing(reason)
}

/// `samples` at 16 kHz as `rate` Hz, through the capture path's resampler run the other way.
fn to_device_rate(samples: &[f32], rate: u32) -> Result<Vec<f32>, AudioError> {
    let mut resampler = StreamResampler::between(SAMPLE_RATE, rate)?;
    let mut out = Vec::with_capacity(samples.len() * rate as usize / SAMPLE_RATE as usize + 1);
    resampler.push(samples, &mut out);
    resampler.finish(&mut out);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clips_are_resampled_to_the_device_rate_keeping_duration_and_level() {
        let tone: Vec<f32> = (0..1600)
            .map(|i| (2.0 * std::f32::consts::PI * 440.0 * i as f32 / 16_000.0).sin())
            .collect();
        let up = to_device_rate(&tone, 48_000).unwrap();
        assert_eq!(up.len(), 4800);
        let peak = up[480..4320].iter().fold(0.0f32, |m, x| m.max(x.abs()));
        assert!((0.95..1.05).contains(&peak), "{peak}");
        assert_eq!(to_device_rate(&tone, 16_000).unwrap(), tone);
    }
}
