//! Everything that can go wrong getting audio in, each with what to do about it.

use std::path::PathBuf;

/// Why audio could not be read, captured or cut into utterances.
///
/// Every variant's message names the file or device and the fix, so a caller can show it as is.
#[derive(Debug, thiserror::Error)]
pub enum AudioError {
    /// There is no usable microphone: no input device, or the chosen one cannot be opened.
    #[error(
        "no microphone: {reason}. Connect a microphone and choose it (the start screen's picker; \
         `tamer-lab listen --list-microphones` lists the input devices), or replay a recorded WAV \
         file instead"
    )]
    NoInputDevice {
        /// What the audio backend said.
        reason: String,
    },
    /// No speaker to play recordings on: no output device, or the chosen one cannot be opened.
    #[error(
        "no speaker: {reason}. Recordings are not played; connect a speaker or choose one \
         (`tamer-lab replay --list-speakers` lists the output devices, `--speaker ID` picks one)"
    )]
    NoOutputDevice {
        /// What the audio backend said.
        reason: String,
    },
    /// The microphone opened, but its sample format cannot be captured.
    #[error(
        "microphone '{device}' delivers {format} samples, which cannot be captured; choose another \
         input device or set this one to 16-bit or 32-bit float in the system's sound settings"
    )]
    UnsupportedInputFormat {
        /// The device's name.
        device: String,
        /// The sample format it offered.
        format: String,
    },
    /// The microphone stopped working during the session (unplugged, or the sound server went away).
    #[error(
        "microphone '{device}' stopped during the session: {reason}. Reconnect it and start \
         listening again; everything that does not need the microphone keeps working"
    )]
    DeviceLost {
        /// The device's name.
        device: String,
        /// What the audio backend said, or that no audio arrived.
        reason: String,
    },
    /// A WAV file could not be opened at all.
    #[error("cannot open audio file {}", path.display())]
    Open {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// A file is not a WAV file, or its WAV data is damaged or truncated.
    #[error(
        "{} is not a readable WAV file ({reason}); give a PCM or float WAV file, e.g. one converted \
         with `sox input -r 16000 -c 1 -b 16 output.wav`",
        path.display()
    )]
    InvalidWav {
        /// The file.
        path: PathBuf,
        /// What the WAV reader found wrong.
        reason: String,
    },
    /// A WAV file is well formed but holds no samples.
    #[error("{} holds no audio samples; record or choose a file with sound in it", path.display())]
    EmptyWav {
        /// The file.
        path: PathBuf,
    },
    /// A sample rate the resampler cannot convert from (zero, or beyond what rubato accepts).
    #[error("cannot resample audio from {rate} Hz to 16 kHz: {reason}")]
    Resample {
        /// The input sample rate.
        rate: u32,
        /// What rubato said.
        reason: String,
    },
}
