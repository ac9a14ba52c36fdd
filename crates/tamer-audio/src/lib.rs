//! Speech input for the teacher: microphone or WAV file in, 16 kHz mono utterances with onset
//! times on the caller's clock out.
//!
//! ## The path
//! Live: [`Microphone::open`] (cpal's default input device or one of [`input_devices`], its
//! own capture thread) ->
//! [`CapturePipeline`] (mix to mono, resample to 16 kHz with rubato, [`Level`] meter, and a
//! [`SegmentMode`]: the [`VoiceActivityDetector`] or [`PushToTalk`]) -> [`CaptureEvent`]s over a
//! channel. Recorded: [`replay_wav`] runs a WAV file through the same pipeline in virtual time,
//! so headless tests and CI replay sessions; [`load_wav`] just reads a file as [`Audio16k`].
//!
//! ## What a consumer sees
//! [`VadEvent::SpeechStarted`] as soon as speech is confirmed (about 100 ms after the onset; the
//! study engine pauses the simulation here), then exactly one [`VadEvent::Utterance`] with the
//! samples, `onset` and `end` (for the transcriber and the feedback's time). Between them, a
//! [`VadEvent::Paused`] at each stop of the speech lets the speech path start transcribing
//! before the close (see [`Utterance::heard_samples`]), and [`VadEvent::Resumed`] says the
//! speech went on after one. Where that transcript is a finished sentence, [`TurnTaker`] lets
//! the speech path end the turn there instead of after the hangover. Silence and steady
//! noise produce neither (noise that switches on mid-session gives one short utterance, see
//! [`VoiceActivityDetector`]). [`CaptureEvent::Level`] readings come 20 times a second.
//!
//! ## Errors
//! Every [`AudioError`] names the file or device and the fix. No microphone is an error value,
//! never a panic, so the rest of the program keeps working without one.
//!
//! ```no_run
//! use tamer_audio::{replay_wav, CaptureEvent, SegmentMode, VadEvent};
//! for event in replay_wav("assets/audio/multi_utterance.wav", 0.0, &SegmentMode::default())? {
//!     if let CaptureEvent::Speech(VadEvent::Utterance(u)) = event {
//!         println!("speech {:.2}-{:.2} s, {} samples", u.onset, u.end, u.samples.len());
//!     }
//! }
//! # Ok::<(), tamer_audio::AudioError>(())
//! ```

mod devices;
mod error;
mod level;
mod mic;
mod pipeline;
mod playback;
mod ptt;
mod replay;
mod resample;
mod sample_clock;
mod turns;
mod vad;
mod wav;

pub use crossbeam_channel;
pub use devices::{AudioDevice, InputDevice, OutputDevice, input_devices, output_devices};
pub use error::AudioError;
pub use level::Level;
pub use mic::{Clock, MicConfig, Microphone, SILENT_DEVICE_TIMEOUT};
pub use pipeline::{CaptureEvent, CapturePipeline, LEVEL_INTERVAL_S, SegmentMode};
pub use playback::Speaker;
pub use ptt::{HISTORY_S, PushToTalk, PushToTalkConfig};
pub use replay::{Replay, hear_clip, replay_wav};
pub use turns::{AtPause, TurnTaker, Turned, take_turns};
pub use vad::{Pause, Utterance, VadConfig, VadEvent, VoiceActivityDetector};
pub use wav::{Audio16k, load_wav, wav_bytes};

/// The sample rate of everything after resampling, and of the committed fixtures (Whisper's).
pub const SAMPLE_RATE: u32 = 16_000;

/// The input sample rates audio is accepted at, from a WAV file or a microphone: telephone
/// quality and below up to the fastest studio rates. The resampler's filter grows with the
/// input rate's ratio to 16 kHz, so a corrupt header's rate of, say, 2 GHz would otherwise
/// ask for gigabytes of memory.
pub const INPUT_RATES: std::ops::RangeInclusive<u32> = 1_000..=768_000;
