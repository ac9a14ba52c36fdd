//! Reading WAV files of any common rate, channel count and sample format, and the errors for
//! files that are missing, empty, corrupt or not WAV at all.

use std::path::Path;

use hound::{SampleFormat, WavSpec, WavWriter};
use tamer_audio::{AudioError, SegmentMode, load_wav, replay_wav};

const AMPLITUDE: f64 = 0.5;

fn sine(rate: u32, frames: usize, freq: f64) -> Vec<f64> {
    (0..frames)
        .map(|i| AMPLITUDE * (2.0 * std::f64::consts::PI * freq * i as f64 / f64::from(rate)).sin())
        .collect()
}

/// Writes `channels` (each a list of samples in [-1, 1]) as a WAV file of the given format.
fn write_wav(path: &Path, rate: u32, bits: u16, format: SampleFormat, channels: &[Vec<f64>]) {
    let spec = WavSpec {
        channels: channels.len() as u16,
        sample_rate: rate,
        bits_per_sample: bits,
        sample_format: format,
    };
    let mut w = WavWriter::create(path, spec).unwrap();
    for i in 0..channels[0].len() {
        for ch in channels {
            match format {
                SampleFormat::Float => w.write_sample(ch[i] as f32).unwrap(),
                SampleFormat::Int => {
                    let max = f64::from((1u32 << (bits - 1)) - 1);
                    let v = (ch[i] * max).round() as i32;
                    if bits == 8 {
                        w.write_sample(v as i8).unwrap()
                    } else {
                        w.write_sample(v).unwrap()
                    }
                }
            }
        }
    }
    w.finalize().unwrap();
}

fn rms(x: &[f32]) -> f64 {
    (x.iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>() / x.len() as f64).sqrt()
}

/// 1.5 s of 44.1 kHz stereo (66 150 frames) must become exactly 24 000 samples at 16 kHz, keep
/// the sine's RMS of 0.5/sqrt(2) = 0.3536 when both channels agree, and cancel to silence when
/// the right channel is the left one inverted (mixing averages the channels).
#[test]
fn stereo_44100_loads_to_the_right_16k_length_and_mix() {
    let dir = tempfile::tempdir().unwrap();
    let left = sine(44_100, 66_150, 440.0);
    let inverted: Vec<f64> = left.iter().map(|v| -v).collect();

    let same = dir.path().join("same.wav");
    write_wav(
        &same,
        44_100,
        16,
        SampleFormat::Int,
        &[left.clone(), left.clone()],
    );
    let audio = load_wav(&same).unwrap();
    assert_eq!(audio.samples.len(), 24_000);
    assert_eq!((audio.source_rate, audio.source_channels), (44_100, 2));
    assert!((audio.duration() - 1.5).abs() < 1e-9);
    let r = rms(&audio.samples[1_000..23_000]);
    assert!((r - 0.353_553).abs() < 2e-3, "rms {r}");

    let opposite = dir.path().join("opposite.wav");
    write_wav(&opposite, 44_100, 16, SampleFormat::Int, &[left, inverted]);
    let audio = load_wav(&opposite).unwrap();
    assert!(rms(&audio.samples) < 1e-4);
}

/// Other rates and formats: (rate, bits, format, frames) -> ceil(frames * 16000 / rate) samples,
/// each with the sine's RMS (8-bit quantisation costs a little accuracy).
#[test]
fn common_rates_and_formats_load() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (48_000, 24, SampleFormat::Int, 48_000, 16_000),
        (22_050, 32, SampleFormat::Float, 22_050, 16_000),
        (8_000, 8, SampleFormat::Int, 8_000, 16_000),
        (16_000, 16, SampleFormat::Int, 12_345, 12_345),
        (11_025, 16, SampleFormat::Int, 1_000, 1_452),
    ];
    for (rate, bits, format, frames, expected) in cases {
        let path = dir.path().join(format!("{rate}_{bits}.wav"));
        write_wav(&path, rate, bits, format, &[sine(rate, frames, 300.0)]);
        let audio = load_wav(&path).unwrap();
        assert_eq!(audio.samples.len(), expected, "{rate} Hz {bits}-bit");
        let edge = expected / 10;
        let r = rms(&audio.samples[edge..expected - edge]);
        assert!(
            (r - 0.353_553).abs() < 5e-3,
            "{rate} Hz {bits}-bit: rms {r}"
        );
    }
}

fn message(e: &AudioError) -> String {
    e.to_string()
}

#[test]
fn missing_file_names_the_file() {
    let err = load_wav("/nonexistent/take_1.wav").unwrap_err();
    assert!(matches!(err, AudioError::Open { .. }), "{err:?}");
    assert!(message(&err).contains("/nonexistent/take_1.wav"), "{err}");
}

#[test]
fn non_wav_file_is_rejected_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notes.wav");
    std::fs::write(&path, "these are my notes, not audio\n".repeat(10)).unwrap();
    let err = load_wav(&path).unwrap_err();
    assert!(matches!(err, AudioError::InvalidWav { .. }), "{err:?}");
    let text = message(&err);
    assert!(
        text.contains("notes.wav") && text.contains("RIFF"),
        "{text}"
    );
}

#[test]
fn empty_wav_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.wav");
    write_wav(&path, 16_000, 16, SampleFormat::Int, &[vec![]]);
    let err = load_wav(&path).unwrap_err();
    assert!(matches!(err, AudioError::EmptyWav { .. }), "{err:?}");
    assert!(message(&err).contains("empty.wav"));
    // A zero-byte file is not a WAV file at all.
    let zero = dir.path().join("zero.wav");
    std::fs::write(&zero, b"").unwrap();
    let err = load_wav(&zero).unwrap_err();
    assert!(matches!(err, AudioError::InvalidWav { .. }), "{err:?}");
    assert!(message(&err).contains("zero.wav"), "{err}");
}

/// A WAV file cut short, in the header or in the data, is reported as damaged, by name.
#[test]
fn truncated_wav_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.wav");
    write_wav(
        &good,
        16_000,
        16,
        SampleFormat::Int,
        &[sine(16_000, 16_000, 300.0)],
    );
    let bytes = std::fs::read(&good).unwrap();
    for (name, len) in [
        ("cut_header.wav", 30),
        ("cut_data.wav", bytes.len() / 2 + 1),
    ] {
        let path = dir.path().join(name);
        std::fs::write(&path, &bytes[..len]).unwrap();
        let err = load_wav(&path).unwrap_err();
        assert!(
            matches!(err, AudioError::InvalidWav { .. }),
            "{name}: {err:?}"
        );
        assert!(message(&err).contains(name), "{err}");
        // The replay path reads files the same way.
        let err = replay_wav(&path, 0.0, &SegmentMode::default())
            .err()
            .unwrap();
        assert!(message(&err).contains(name), "{err}");
    }
}

/// Found by `tests/integration/fuzz_wav.rs`: a header whose sample rate is 2 147 483 647 Hz (its byte rate
/// made consistent) sized the resampler's filter by the rate and asked for 8.6 GB, aborting
/// the process. A rate outside the supported range is refused by name before any sample is
/// read, by both readers.
#[test]
fn an_absurd_sample_rate_in_the_header_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad_rate.wav");
    write_wav(
        &path,
        16_000,
        16,
        SampleFormat::Int,
        &[sine(16_000, 1_600, 300.0)],
    );
    let mut bytes = std::fs::read(&path).unwrap();
    for (rate, ok) in [
        (u32::MAX / 2, false),
        (768_001, false),
        (999, false),
        (768_000, true),
    ] {
        bytes[24..28].copy_from_slice(&rate.to_le_bytes());
        bytes[28..32].copy_from_slice(&(rate * 2).to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        match load_wav(&path) {
            Ok(audio) => assert!(ok && audio.source_rate == rate, "{rate}"),
            Err(err) => {
                assert!(!ok, "{rate}: {err}");
                assert!(matches!(err, AudioError::InvalidWav { .. }), "{err:?}");
                let text = message(&err);
                assert!(
                    text.contains("bad_rate.wav") && text.contains(&format!("{rate} Hz")),
                    "{text}"
                );
                let err = replay_wav(&path, 0.0, &SegmentMode::default())
                    .err()
                    .unwrap();
                assert!(message(&err).contains("bad_rate.wav"), "{err}");
            }
        }
    }
}

#[test]
fn wav_bytes_load_back_sample_for_sample_at_16_bit_precision() {
    let samples: Vec<f32> = sine(16_000, 8_000, 440.0)
        .into_iter()
        .map(|x| x as f32)
        .chain([1.5, -1.5])
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("utterance.wav");
    std::fs::write(&path, tamer_audio::wav_bytes(&samples)).unwrap();
    let audio = load_wav(&path).unwrap();
    assert_eq!((audio.source_rate, audio.source_channels), (16_000, 1));
    assert_eq!(audio.samples.len(), samples.len());
    for (a, b) in audio.samples.iter().zip(&samples) {
        assert!(
            (a - b.clamp(-1.0, 1.0)).abs() < 1.0 / 16_000.0,
            "{a} vs {b}"
        );
    }
}
