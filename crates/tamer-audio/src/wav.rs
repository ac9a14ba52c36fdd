//! Reading WAV files of any common rate, channel count and sample format.

use std::path::Path;

use hound::{SampleFormat, WavReader, WavSpec, WavWriter};

use crate::resample::StreamResampler;
use crate::{AudioError, INPUT_RATES, SAMPLE_RATE};

/// Mono audio at 16 kHz, the rate Whisper and the detector work at.
#[derive(Clone, Debug, PartialEq)]
pub struct Audio16k {
    /// Samples in [-1, 1], 16 000 per second.
    pub samples: Vec<f32>,
    /// The sample rate of the file it came from.
    pub source_rate: u32,
    /// The channel count of the file it came from (mixed down to one by averaging).
    pub source_channels: u16,
}

impl Audio16k {
    /// Length in seconds.
    pub fn duration(&self) -> f64 {
        self.samples.len() as f64 / f64::from(SAMPLE_RATE)
    }
}

/// A WAV file as stored: interleaved samples in [-1, 1] at the file's own rate.
pub(crate) struct RawWav {
    pub(crate) samples: Vec<f32>,
    pub(crate) rate: u32,
    pub(crate) channels: u16,
}

/// Reads `path` (8/16/24/32-bit integer or 32-bit float PCM, any rate in [`INPUT_RATES`] and
/// any channel count), mixes it
/// to mono and resamples it to 16 kHz with the same streaming resampler the microphone uses.
///
/// Errors name the file: [`AudioError::Open`] (missing, unreadable), [`AudioError::InvalidWav`]
/// (not a WAV file, corrupt or truncated), [`AudioError::EmptyWav`] (no samples).
pub fn load_wav(path: impl AsRef<Path>) -> Result<Audio16k, AudioError> {
    let raw = read_wav(path.as_ref())?;
    let mono = mix_to_mono(&raw.samples, raw.channels);
    let mut resampler = StreamResampler::new(raw.rate)?;
    let mut samples = Vec::with_capacity(
        (mono.len() as f64 * f64::from(SAMPLE_RATE) / f64::from(raw.rate)) as usize + 1,
    );
    resampler.push(&mono, &mut samples);
    resampler.finish(&mut samples);
    Ok(Audio16k {
        samples,
        source_rate: raw.rate,
        source_channels: raw.channels,
    })
}

/// `samples` (16 kHz mono, [-1, 1]) as the bytes of a 16-bit PCM WAV file: what a study
/// session keeps of each utterance. Built in memory so the caller decides how the file
/// reaches the disk (the study writes it crash-safely).
pub fn wav_bytes(samples: &[f32]) -> Vec<u8> {
    let spec = WavSpec {
        channels: 1,
        sample_rate: SAMPLE_RATE,
        bits_per_sample: 16,
        sample_format: SampleFormat::Int,
    };
    let mut bytes = std::io::Cursor::new(Vec::with_capacity(44 + 2 * samples.len()));
    // Writing to memory cannot fail but for a file over 4 GiB, hours longer than an utterance.
    let mut writer = WavWriter::new(&mut bytes, spec).expect("a WAV header in memory");
    for &x in samples {
        let value = (x.clamp(-1.0, 1.0) * f32::from(i16::MAX)).round() as i16;
        writer.write_sample(value).expect("a sample in memory");
    }
    writer.finalize().expect("a WAV file in memory");
    bytes.into_inner()
}

/// Reads a WAV file without converting it, for the replay path (which resamples as it streams).
pub(crate) fn read_wav(path: &Path) -> Result<RawWav, AudioError> {
    let invalid = |reason: String| AudioError::InvalidWav {
        path: path.to_path_buf(),
        reason,
    };
    let file = std::fs::File::open(path).map_err(|source| AudioError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    // Past opening, every failure (short read included) means the contents are not a good WAV.
    let reader = WavReader::new(std::io::BufReader::new(file)).map_err(|e| invalid(describe(e)))?;
    let spec = reader.spec();
    if !INPUT_RATES.contains(&spec.sample_rate) {
        return Err(invalid(format!(
            "the header gives a sample rate of {} Hz; supported are {} to {} Hz",
            spec.sample_rate,
            INPUT_RATES.start(),
            INPUT_RATES.end()
        )));
    }
    let samples: Result<Vec<f32>, hound::Error> = match (spec.sample_format, spec.bits_per_sample) {
        (SampleFormat::Float, 32) => reader.into_samples::<f32>().collect(),
        (SampleFormat::Int, bits @ 8..=32) => {
            let scale = 1.0 / (1u64 << (bits - 1)) as f32;
            reader
                .into_samples::<i32>()
                .map(|s| s.map(|v| v as f32 * scale))
                .collect()
        }
        (format, bits) => {
            return Err(invalid(format!(
                "{bits}-bit {format:?} samples are not supported"
            )));
        }
    };
    let samples = samples.map_err(|e| invalid(describe(e)))?;
    if samples.is_empty() {
        return Err(AudioError::EmptyWav {
            path: path.to_path_buf(),
        });
    }
    Ok(RawWav {
        samples,
        rate: spec.sample_rate,
        channels: spec.channels,
    })
}

/// Averages interleaved channels into one (a no-op copy for mono).
pub(crate) fn mix_to_mono(interleaved: &[f32], channels: u16) -> Vec<f32> {
    let channels = usize::from(channels.max(1));
    if channels == 1 {
        return interleaved.to_vec();
    }
    let scale = 1.0 / channels as f32;
    interleaved
        .chunks_exact(channels)
        .map(|frame| frame.iter().sum::<f32>() * scale)
        .collect()
}

fn describe(e: hound::Error) -> String {
    match e {
        hound::Error::IoError(e) => format!("the file ends early or cannot be read: {e}"),
        hound::Error::FormatError(what) if what.contains("RIFF") => {
            "it does not start with a RIFF/WAVE header".into()
        }
        other => other.to_string(),
    }
}
