//! Replaying recorded sessions in virtual time through the live pipeline.

use std::path::PathBuf;

use hound::{SampleFormat, WavSpec, WavWriter};
use tamer_audio::{CaptureEvent, LEVEL_INTERVAL_S, SegmentMode, VadEvent, load_wav, replay_wav};

fn multi() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/audio/multi_utterance.wav")
}

/// (onset, end) of every utterance in a replay.
fn spans(events: impl Iterator<Item = CaptureEvent>) -> Vec<(f64, f64)> {
    events
        .filter_map(|e| match e {
            CaptureEvent::Speech(VadEvent::Utterance(u)) => Some((u.onset, u.end)),
            _ => None,
        })
        .collect()
}

/// The clock is the caller's: starting the replay at 1000 s moves every time by exactly 1000 s.
#[test]
fn times_follow_the_start_time() {
    let mode = SegmentMode::default();
    let at_zero = spans(replay_wav(multi(), 0.0, &mode).unwrap());
    let at_1000 = spans(replay_wav(multi(), 1000.0, &mode).unwrap());
    assert_eq!(at_zero.len(), 5);
    for (a, b) in at_zero.iter().zip(&at_1000) {
        assert!((b.0 - a.0 - 1000.0).abs() < 1e-6 && (b.1 - a.1 - 1000.0).abs() < 1e-6);
    }
}

/// The same recording as 32 kHz stereo (each sample repeated, both channels equal) goes through
/// mixing and the streaming resampler and must give the same utterances within one 20 ms frame.
#[test]
fn other_rate_and_channels_give_the_same_utterances() {
    let audio = load_wav(multi()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("multi_32k_stereo.wav");
    let spec = WavSpec {
        channels: 2,
        sample_rate: 32_000,
        bits_per_sample: 16,
        sample_format: SampleFormat::Int,
    };
    let mut w = WavWriter::create(&path, spec).unwrap();
    for &s in &audio.samples {
        let v = (s * 32_767.0).round() as i16;
        for _ in 0..4 {
            w.write_sample(v).unwrap();
        }
    }
    w.finalize().unwrap();
    let mode = SegmentMode::default();
    let reference = spans(replay_wav(multi(), 0.0, &mode).unwrap());
    let converted = spans(replay_wav(&path, 0.0, &mode).unwrap());
    assert_eq!(reference.len(), converted.len());
    for (a, b) in reference.iter().zip(&converted) {
        assert!(
            (a.0 - b.0).abs() <= 0.0201 && (a.1 - b.1).abs() <= 0.0201,
            "{a:?} vs {b:?}"
        );
    }
}

/// One timeline: events come in the order of their times, with a level reading every 50 ms
/// (11.396 s of audio -> 227 readings at 0.05, 0.10, ... s).
#[test]
fn events_are_time_ordered_with_levels_every_interval() {
    let events: Vec<CaptureEvent> = replay_wav(multi(), 0.0, &SegmentMode::default())
        .unwrap()
        .collect();
    let times: Vec<f64> = events
        .iter()
        .map(|e| match e {
            CaptureEvent::Speech(s) => s.emitted_at(),
            CaptureEvent::Level(l) => l.time,
            CaptureEvent::DeviceLost(e) => panic!("replay cannot lose a device: {e}"),
        })
        .collect();
    assert!(
        times.windows(2).all(|w| w[0] <= w[1] + 1e-9),
        "out of order"
    );
    let levels: Vec<f64> = events
        .iter()
        .filter_map(|e| match e {
            CaptureEvent::Level(l) => Some(l.time),
            _ => None,
        })
        .collect();
    // One reading per whole interval of the recording (11.714 s at 50 ms: 234).
    let duration_s = load_wav(multi()).unwrap().samples.len() as f64 / 16_000.0;
    assert_eq!(
        levels.len(),
        (duration_s / LEVEL_INTERVAL_S).floor() as usize
    );
    assert!(levels.len() > 200);
    for (i, t) in levels.iter().enumerate() {
        assert!((t - (i + 1) as f64 * LEVEL_INTERVAL_S).abs() < 1e-9);
    }
}

/// Level readings on a known signal through the whole path: a 48 kHz sine of amplitude 0.25
/// has RMS 0.1768 (-15.05 dBFS) once resampled; silence before it reads -120 dBFS.
#[test]
fn level_meter_reads_a_known_sine() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sine_48k.wav");
    let spec = WavSpec {
        channels: 1,
        sample_rate: 48_000,
        bits_per_sample: 32,
        sample_format: SampleFormat::Float,
    };
    let mut w = WavWriter::create(&path, spec).unwrap();
    for i in 0..96_000 {
        let v = if i < 48_000 {
            0.0
        } else {
            0.25 * (2.0 * std::f32::consts::PI * 1_000.0 * i as f32 / 48_000.0).sin()
        };
        w.write_sample(v).unwrap();
    }
    w.finalize().unwrap();
    let levels: Vec<_> = replay_wav(&path, 0.0, &SegmentMode::default())
        .unwrap()
        .filter_map(|e| match e {
            CaptureEvent::Level(l) => Some(l),
            _ => None,
        })
        .collect();
    assert_eq!(levels.len(), 40);
    for l in &levels[..18] {
        assert_eq!(l.rms_dbfs(), -120.0, "{l:?}");
    }
    for l in &levels[22..39] {
        assert!((l.rms - 0.176_777).abs() < 1e-3, "{l:?}");
        assert!((l.rms_dbfs() + 15.05).abs() < 0.05, "{l:?}");
        assert!((l.peak - 0.25).abs() < 5e-3, "{l:?}");
    }
}
