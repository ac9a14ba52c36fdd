//! Live capture from an input device (cpal's default, or one the experimenter picked from
//! [`input_devices`]), on a thread of its own.
//!
//! The sound card's callback only converts samples to f32 and hands them over a bounded channel
//! without waiting (if the channel is ever full, the lost samples are counted and replaced by
//! silence, so the sample clock stays right). A capture thread runs them through the
//! [`CapturePipeline`] and sends [`CaptureEvent`]s over an unbounded channel: neither thread
//! ever waits for the consumer, so transcription can take as long as it likes.
//!
//! Times are on the caller's clock: each callback reads `clock()` as it arrives, and
//! [`SampleClock`](crate::sample_clock) places the samples from those arrival times (the
//! earliest bound over the stream's first moments, then a regular check for a device that
//! drifts). The capture thread holds those first moments' audio until the start is known.
//! A device that fails, or delivers nothing for [`SILENT_DEVICE_TIMEOUT`], ends the session
//! with [`CaptureEvent::DeviceLost`] after any utterance in progress.

use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use cpal::traits::{DeviceTrait, StreamTrait};
use cpal::{ErrorKind, FromSample, SampleFormat, SizedSample};
use crossbeam_channel::{Receiver, Sender, bounded, select, unbounded};

use crate::AudioError;
use crate::devices::{self, Direction};
use crate::pipeline::{CaptureEvent, CapturePipeline, SegmentMode};
use crate::sample_clock::{Alignment, Anchor, SampleClock};

/// The caller's clock in seconds, read as each device callback arrives and on push-to-talk
/// presses. It must run at real time: the samples are placed on it by their arrival.
pub type Clock = Arc<dyn Fn() -> f64 + Send + Sync>;

/// A device that delivers no audio for this long counts as lost (unplugged without an error).
pub const SILENT_DEVICE_TIMEOUT: Duration = Duration::from_secs(2);

/// Settings of [`Microphone::open`].
#[derive(Clone)]
pub struct MicConfig {
    /// How speech is cut into utterances.
    pub mode: SegmentMode,
    /// The clock the event times are on.
    pub clock: Clock,
    /// The device to open, by its [`InputDevice::id`]; `None` opens the system's default.
    pub device: Option<String>,
}

impl MicConfig {
    /// The default microphone cutting by `mode`, with times from `clock`.
    pub fn new(mode: SegmentMode, clock: Clock) -> Self {
        Self {
            mode,
            clock,
            device: None,
        }
    }

    /// The same, on the device with this [`InputDevice::id`] (`None`: the default).
    pub fn on_device(self, device: Option<String>) -> Self {
        Self { device, ..self }
    }
}

/// An input device the audio system lists, for a microphone picker.
impl Default for MicConfig {
    /// The default device and detector settings; times are seconds since this call.
    fn default() -> Self {
        let t0 = Instant::now();
        Self::new(
            SegmentMode::default(),
            Arc::new(move || t0.elapsed().as_secs_f64()),
        )
    }
}

enum Control {
    Press(f64),
    Release(f64),
    Stop,
}

/// Samples from one device callback, and how many were lost before them.
struct Chunk {
    samples: Vec<f32>,
    dropped_before: usize,
    /// When the callback that delivered them ran, on the caller's clock.
    arrived_at: f64,
}

impl Chunk {
    /// The frames lost before it and the frames it delivers, with `channels` samples a frame.
    fn frames(&self, channels: usize) -> (usize, usize) {
        (
            self.dropped_before / channels,
            self.samples.len() / channels,
        )
    }
}

/// A running capture session; dropping it stops the device.
pub struct Microphone {
    device: String,
    sample_rate: u32,
    channels: u16,
    events: Receiver<CaptureEvent>,
    control: Sender<Control>,
    clock: Clock,
    thread: Option<JoinHandle<()>>,
}

/// The device that opened and the format it delivers.
#[derive(Clone)]
struct Opened {
    device: String,
    sample_rate: u32,
    channels: u16,
}

impl Microphone {
    /// Opens the configured input device (the default unless [`MicConfig::device`] names
    /// one) and starts capturing.
    ///
    /// Fails with [`AudioError::NoInputDevice`] when there is no microphone (or the default one
    /// cannot be opened) and [`AudioError::UnsupportedInputFormat`] for exotic sample formats.
    pub fn open(config: MicConfig) -> Result<Self, AudioError> {
        let (events_tx, events_rx) = unbounded();
        let (control_tx, control_rx) = unbounded();
        let (ready_tx, ready_rx) = bounded(1);
        let clock = config.clock.clone();
        let thread = std::thread::Builder::new()
            .name("tamer-audio capture".into())
            .spawn(move || capture_thread(config, events_tx, control_rx, ready_tx))
            .map_err(|e| AudioError::NoInputDevice {
                reason: format!("cannot start the capture thread: {e}"),
            })?;
        let opened = ready_rx.recv();
        match opened {
            Ok(Ok(o)) => Ok(Self {
                device: o.device,
                sample_rate: o.sample_rate,
                channels: o.channels,
                events: events_rx,
                control: control_tx,
                clock,
                thread: Some(thread),
            }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => {
                let _ = thread.join();
                Err(AudioError::NoInputDevice {
                    reason: "the capture thread stopped while opening the device".into(),
                })
            }
        }
    }

    /// Speech events, level readings and, last, [`CaptureEvent::DeviceLost`] if the device fails.
    pub fn events(&self) -> &Receiver<CaptureEvent> {
        &self.events
    }

    /// Push-to-talk press, timed now on the caller's clock (ignored in detector mode).
    pub fn press(&self) {
        let _ = self.control.send(Control::Press((self.clock)()));
    }

    /// Push-to-talk release, timed now on the caller's clock (ignored in detector mode).
    pub fn release(&self) {
        let _ = self.control.send(Control::Release((self.clock)()));
    }

    /// The device's name, for the GUI.
    pub fn device_name(&self) -> &str {
        &self.device
    }

    /// The device's own sample rate (before resampling to 16 kHz).
    pub fn device_sample_rate(&self) -> u32 {
        self.sample_rate
    }

    /// The device's channel count (mixed to mono).
    pub fn device_channels(&self) -> u16 {
        self.channels
    }
}

impl Drop for Microphone {
    fn drop(&mut self) {
        let _ = self.control.send(Control::Stop);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn no_device(reason: impl std::fmt::Display) -> AudioError {
    Direction::Input.missing(reason)
}

/// Owns the cpal stream (which must stay on the thread that made it) and runs the pipeline.
fn capture_thread(
    config: MicConfig,
    events: Sender<CaptureEvent>,
    control: Receiver<Control>,
    ready: Sender<Result<Opened, AudioError>>,
) {
    let (chunk_tx, chunks) = bounded::<Chunk>(256);
    let (fail_tx, failures) = bounded::<cpal::Error>(4);
    let started = (|| {
        let device = devices::find(Direction::Input, config.device.as_deref())?;
        let name = device.to_string();
        let supported = device
            .default_input_config()
            .map_err(|e| no_device(format!("input device '{name}': {e}")))?;
        let format = supported.sample_format();
        if to_f32_converter(format).is_none() {
            return Err(AudioError::UnsupportedInputFormat {
                device: name,
                format: format.to_string(),
            });
        }
        let stream_config = supported.config();
        let mut dropped = 0usize;
        let clock = config.clock.clone();
        let stream = device
            .build_input_stream_raw(
                stream_config,
                format,
                move |data: &cpal::Data, _: &cpal::InputCallbackInfo| {
                    let arrived_at = clock();
                    let convert = to_f32_converter(data.sample_format()).expect("checked at open");
                    let chunk = Chunk {
                        samples: convert(data),
                        dropped_before: dropped,
                        arrived_at,
                    };
                    match chunk_tx.try_send(chunk) {
                        Ok(()) => dropped = 0,
                        Err(e) => dropped += e.into_inner().samples.len(),
                    }
                },
                move |err: cpal::Error| match err.kind() {
                    ErrorKind::Xrun | ErrorKind::DeviceChanged | ErrorKind::RealtimeDenied => {}
                    _ => {
                        let _ = fail_tx.try_send(err);
                    }
                },
                Some(Duration::from_secs(2)),
            )
            .map_err(|e| no_device(format!("input device '{name}': {e}")))?;
        let (rate, channels, mode) = (
            stream_config.sample_rate,
            stream_config.channels,
            config.mode,
        );
        CapturePipeline::new(rate, channels, &mode, 0.0)?;
        let pipeline = move |start_time| {
            CapturePipeline::new(rate, channels, &mode, start_time).expect("checked at open")
        };
        stream
            .play()
            .map_err(|e| no_device(format!("input device '{name}': {e}")))?;
        Ok((stream, pipeline, name, stream_config))
    })();
    let (_stream, pipeline, device, stream_config) = match started {
        Ok(s) => s,
        Err(e) => {
            let _ = ready.send(Err(e));
            return;
        }
    };
    let opened = Opened {
        device,
        sample_rate: stream_config.sample_rate,
        channels: stream_config.channels,
    };
    let _ = ready.send(Ok(opened.clone()));
    run_capture(
        opened,
        pipeline,
        Channels {
            chunks,
            control,
            failures,
            events,
        },
        SILENT_DEVICE_TIMEOUT,
    );
}

/// The channels the capture loop reads from and writes to.
struct Channels {
    chunks: Receiver<Chunk>,
    control: Receiver<Control>,
    failures: Receiver<cpal::Error>,
    events: Sender<CaptureEvent>,
}

/// The capture loop: audio, push-to-talk and failures in; events out; until stopped or lost.
///
/// `new_pipeline` builds the pipeline at the stream's start once [`Anchor`] knows it; until
/// then audio and push-to-talk wait.
fn run_capture(
    stream: Opened,
    new_pipeline: impl FnOnce(f64) -> CapturePipeline,
    ch: Channels,
    silent_timeout: Duration,
) {
    let channels = usize::from(stream.channels.max(1));
    let mut stage = Stage::Anchoring {
        anchor: Anchor::new(stream.sample_rate),
        held: Vec::new(),
        presses: Vec::new(),
        new_pipeline: Some(new_pipeline),
    };
    let mut out = Vec::new();
    let mut last_audio = Instant::now();
    let lost = loop {
        select! {
            recv(ch.chunks) -> chunk => match chunk {
                Ok(chunk) => {
                    stage.hear(chunk, stream.sample_rate, channels, &mut out);
                    last_audio = Instant::now();
                }
                Err(_) => break Some("the audio stream closed".to_string()),
            },
            recv(ch.control) -> msg => match msg {
                Ok(Control::Stop) | Err(_) => break None,
                Ok(control) => stage.control(control, &mut out),
            },
            recv(ch.failures) -> err => break Some(match err {
                Ok(e) => e.to_string(),
                Err(_) => "the audio stream closed".to_string(),
            }),
            default(silent_timeout / 8) => {
                if last_audio.elapsed() > silent_timeout {
                    break Some(format!(
                        "no audio arrived for {:.1} s",
                        silent_timeout.as_secs_f64()
                    ));
                }
            }
        }
        for e in out.drain(..) {
            let _ = ch.events.send(e);
        }
    };
    stage.finish(stream.sample_rate, channels, &mut out);
    if let Some(reason) = lost {
        out.push(CaptureEvent::DeviceLost(AudioError::DeviceLost {
            device: stream.device,
            reason: reason.trim_end_matches('.').to_string(),
        }));
    }
    for e in out.drain(..) {
        let _ = ch.events.send(e);
    }
}

/// Before the stream's start is known, and after.
enum Stage<F> {
    Anchoring {
        anchor: Anchor,
        held: Vec<Chunk>,
        presses: Vec<Control>,
        new_pipeline: Option<F>,
    },
    Running {
        /// Boxed: the pipeline's buffers make it far larger than the anchoring stage.
        pipeline: Box<CapturePipeline>,
        clock: SampleClock,
    },
}

impl<F: FnOnce(f64) -> CapturePipeline> Stage<F> {
    /// Takes one callback's samples: held until the start is known, then on the count.
    fn hear(&mut self, chunk: Chunk, rate: u32, channels: usize, out: &mut Vec<CaptureEvent>) {
        match self {
            Self::Running { pipeline, clock } => {
                push_on_count(pipeline, clock, &chunk, channels, out);
            }
            Self::Anchoring { anchor, held, .. } => {
                let (lost, frames) = chunk.frames(channels);
                let start = anchor.observe(lost, frames, chunk.arrived_at);
                held.push(chunk);
                if let Some(start) = start {
                    self.run_from(start, rate, channels, out);
                }
            }
        }
    }

    /// Builds the pipeline at `start` and passes it what was held.
    fn run_from(&mut self, start: f64, rate: u32, channels: usize, out: &mut Vec<CaptureEvent>) {
        let Self::Anchoring {
            held,
            presses,
            new_pipeline,
            ..
        } = self
        else {
            return;
        };
        let mut pipeline = new_pipeline.take().expect("built once")(start);
        let mut clock = SampleClock::new(rate, start);
        for chunk in held.drain(..) {
            push_on_count(&mut pipeline, &mut clock, &chunk, channels, out);
        }
        for control in presses.drain(..) {
            press_or_release(&mut pipeline, control, out);
        }
        *self = Self::Running {
            pipeline: Box::new(pipeline),
            clock,
        };
    }

    /// Ends the stream. One that stopped within the anchor's window is placed by the
    /// bounds its callbacks gave, so that nothing it heard is lost.
    fn finish(&mut self, rate: u32, channels: usize, out: &mut Vec<CaptureEvent>) {
        if let Self::Anchoring { anchor, held, .. } = self
            && let Some(start) = anchor.earliest()
            && !held.is_empty()
        {
            self.run_from(start, rate, channels, out);
        }
        if let Self::Running { pipeline, .. } = self {
            pipeline.finish(out);
        }
    }

    /// A push-to-talk press or release: applied, or kept until the pipeline exists.
    fn control(&mut self, control: Control, out: &mut Vec<CaptureEvent>) {
        match self {
            Self::Anchoring { presses, .. } => presses.push(control),
            Self::Running { pipeline, .. } => press_or_release(pipeline, control, out),
        }
    }
}

/// Puts one callback's samples on the count: silence first where frames were lost or the
/// device ran slow, fewer samples where it ran fast.
fn push_on_count(
    pipeline: &mut CapturePipeline,
    clock: &mut SampleClock,
    chunk: &Chunk,
    channels: usize,
    out: &mut Vec<CaptureEvent>,
) {
    let (lost, frames) = chunk.frames(channels);
    match clock.align(lost, frames, chunk.arrived_at) {
        Alignment::Pad(0) => pipeline.push(&chunk.samples, out),
        Alignment::Pad(silence) => {
            pipeline.push(&vec![0.0; silence * channels], out);
            pipeline.push(&chunk.samples, out);
        }
        Alignment::Drop(n) => pipeline.push(&chunk.samples[n * channels..], out),
    }
}

/// Applies a push-to-talk press or release (the loop handles `Stop`).
fn press_or_release(pipeline: &mut CapturePipeline, control: Control, out: &mut Vec<CaptureEvent>) {
    match control {
        Control::Press(t) => pipeline.press(t, out),
        Control::Release(t) => pipeline.release(t, out),
        Control::Stop => {}
    }
}

/// The function turning a callback's samples into f32, for the formats we capture.
fn to_f32_converter(format: SampleFormat) -> Option<fn(&cpal::Data) -> Vec<f32>> {
    fn convert<T: SizedSample>(data: &cpal::Data) -> Vec<f32>
    where
        f32: FromSample<T>,
    {
        data.as_slice::<T>()
            .map(|s| s.iter().map(|&x| f32::from_sample_(x)).collect())
            .unwrap_or_default()
    }
    Some(match format {
        SampleFormat::F32 => convert::<f32>,
        SampleFormat::F64 => convert::<f64>,
        SampleFormat::I8 => convert::<i8>,
        SampleFormat::I16 => convert::<i16>,
        SampleFormat::I32 => convert::<i32>,
        SampleFormat::U8 => convert::<u8>,
        SampleFormat::U16 => convert::<u16>,
        SampleFormat::U32 => convert::<u32>,
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{VadConfig, VadEvent};

    /// The capture loop running on a thread, with the senders a device would use.
    struct Harness {
        chunks: Sender<Chunk>,
        control: Sender<Control>,
        failures: Sender<cpal::Error>,
        events: Receiver<CaptureEvent>,
        thread: std::thread::JoinHandle<()>,
    }

    fn start(timeout: Duration) -> Harness {
        let (chunk_tx, chunks) = bounded(16);
        let (control_tx, control) = unbounded();
        let (fail_tx, failures) = bounded(4);
        let (events, events_rx) = unbounded();
        let mode = SegmentMode::Vad(VadConfig::default());
        let pipeline = move |start| CapturePipeline::new(16_000, 1, &mode, start).unwrap();
        let stream = Opened {
            device: "test mic".into(),
            sample_rate: 16_000,
            channels: 1,
        };
        let ch = Channels {
            chunks,
            control,
            failures,
            events,
        };
        Harness {
            chunks: chunk_tx,
            control: control_tx,
            failures: fail_tx,
            events: events_rx,
            thread: std::thread::spawn(move || run_capture(stream, pipeline, ch, timeout)),
        }
    }

    /// Samples delivered by a callback at `arrived_at` s, after `dropped_before` were lost.
    fn chunk(samples: Vec<f32>, dropped_before: usize, arrived_at: f64) -> Chunk {
        Chunk {
            samples,
            dropped_before,
            arrived_at,
        }
    }

    /// The speech onsets the capture loop reports for these callbacks, then a stop.
    fn onsets_of(sent: Vec<Chunk>) -> Vec<f64> {
        let h = start(Duration::from_secs(60));
        for c in sent {
            h.chunks.send(c).unwrap();
        }
        std::thread::sleep(Duration::from_millis(100));
        h.control.send(Control::Stop).unwrap();
        h.thread.join().unwrap();
        h.events
            .try_iter()
            .filter_map(|e| match e {
                CaptureEvent::Speech(VadEvent::SpeechStarted { onset, .. }) => Some(onset),
                _ => None,
            })
            .collect()
    }

    fn tone(n: usize) -> Vec<f32> {
        (0..n)
            .map(|i| 0.3 * (2.0 * std::f32::consts::PI * 300.0 * i as f32 / 16_000.0).sin())
            .collect()
    }

    /// The device fails while someone speaks (0.5 s silence, then 0.4 s of tone): the utterance
    /// heard so far is delivered (onset 0.5 s), then DeviceLost naming the device and reason.
    #[test]
    fn device_lost_mid_utterance_delivers_speech_then_the_error() {
        let Harness {
            chunks,
            control: _control,
            failures,
            events,
            thread: t,
        } = start(Duration::from_secs(60));
        chunks.send(chunk(vec![0.0; 8_000], 0, 0.5)).unwrap();
        chunks.send(chunk(tone(6_400), 0, 0.9)).unwrap();
        std::thread::sleep(Duration::from_millis(100));
        failures
            .send(cpal::Error::new(ErrorKind::DeviceNotAvailable))
            .unwrap();
        t.join().unwrap();
        let speech: Vec<_> = events
            .try_iter()
            .filter(|e| !matches!(e, CaptureEvent::Level(_)))
            .collect();
        assert_eq!(speech.len(), 3, "{speech:?}");
        assert!(
            matches!(speech[0], CaptureEvent::Speech(VadEvent::SpeechStarted { onset, .. }) if onset == 0.5)
        );
        assert!(
            matches!(&speech[1], CaptureEvent::Speech(VadEvent::Utterance(u)) if u.onset == 0.5)
        );
        let CaptureEvent::DeviceLost(err) = &speech[2] else {
            panic!("{:?}", speech[2])
        };
        let text = err.to_string();
        assert!(
            text.contains("'test mic'") && text.contains("not available"),
            "{text}"
        );
    }

    /// Samples the callback could not hand over are replaced by silence, so later times stay
    /// right: 0.5 s sent, 0.5 s dropped, then the tone: its onset is at 1.0 s, not 0.5 s.
    #[test]
    fn dropped_samples_keep_the_clock() {
        let onsets = onsets_of(vec![
            chunk(vec![0.0; 8_000], 0, 0.5),
            chunk(tone(8_000), 8_000, 1.5),
        ]);
        assert_eq!(onsets, vec![1.0]);
    }

    /// The stream's start comes from its callbacks' arrivals, not from when it was opened:
    /// four callbacks of 2,000 zeros arriving at 2.125, 2.45 (0.2 s late), 2.375 and 2.5 s
    /// put the first sample at 2.0 s, so the tone after 0.5 s of silence starts at 2.5 s.
    #[test]
    fn the_start_is_the_earliest_arrival_bound() {
        let mut sent: Vec<Chunk> = [2.125, 2.45, 2.375, 2.5]
            .into_iter()
            .map(|at| chunk(vec![0.0; 2_000], 0, at))
            .collect();
        sent.push(chunk(tone(6_400), 0, 2.9));
        sent.push(chunk(vec![0.0; 8_000], 0, 3.4));
        assert_eq!(onsets_of(sent), vec![2.5]);
    }

    /// A stream stopped before its start is settled still delivers what it heard: 0.1 s of
    /// silence and 0.3 s of tone, arriving at 1.1 and 1.4 s, give an utterance at 1.1 s.
    #[test]
    fn a_stream_shorter_than_the_anchor_window_keeps_its_speech() {
        let onsets = onsets_of(vec![
            chunk(vec![0.0; 1_600], 0, 1.1),
            chunk(tone(4_800), 0, 1.4),
        ]);
        assert_eq!(onsets.len(), 1, "{onsets:?}");
        assert!((onsets[0] - 1.1).abs() < 1e-9, "{onsets:?}");
    }

    /// A device that goes quiet without an error (unplugged on some systems) is reported lost.
    #[test]
    fn silent_device_is_reported_lost() {
        let h = start(Duration::from_millis(200));
        let (events, t) = (h.events, h.thread);
        t.join().unwrap();
        let last = events.try_iter().last().unwrap();
        let CaptureEvent::DeviceLost(err) = last else {
            panic!("{last:?}")
        };
        assert!(
            err.to_string().contains("no audio arrived for 0.2 s"),
            "{err}"
        );
    }
}
