//! The detector on the replay fixture with white noise added at known speech-to-noise ratios.

use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tamer_audio::{CaptureEvent, CapturePipeline, SegmentMode, VadEvent, load_wav};

/// Where the fixture script put the five phrases: `segments` of multi_utterance.wav in
/// fixtures.json (read, not copied, so re-voicing the fixtures cannot leave this test stale).
fn known_segments() -> Vec<(f64, f64)> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/audio/fixtures.json");
    let fixtures: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let multi = fixtures["fixtures"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["file"] == "multi_utterance.wav")
        .unwrap();
    let segments: Vec<(f64, f64)> = multi["segments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| (s["onset_s"].as_f64().unwrap(), s["end_s"].as_f64().unwrap()))
        .collect();
    assert_eq!(segments.len(), 5, "fixtures.json lists five phrases");
    segments
}

/// RMS over the speech segments alone, as the fixture script measures SNR.
fn speech_rms(samples: &[f32]) -> f64 {
    let mut sum = 0.0;
    let mut n = 0usize;
    for (onset, end) in known_segments() {
        for &s in &samples[(onset * 16_000.0) as usize..(end * 16_000.0) as usize] {
            sum += f64::from(s) * f64::from(s);
            n += 1;
        }
    }
    (sum / n as f64).sqrt()
}

/// An utterance found: (onset, end) and the span its samples cover.
struct Found {
    onset: f64,
    end: f64,
    covers: (f64, f64),
}

/// The utterances found with uniform white noise at `snr_db` below the speech.
fn detect_with_noise(snr_db: f64, seed: u64) -> Vec<Found> {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/audio/multi_utterance.wav");
    let clean = load_wav(path).unwrap().samples;
    let noise_rms = speech_rms(&clean) / 10f64.powf(snr_db / 20.0);
    // Uniform on [-a, a] has RMS a/sqrt(3).
    let a = noise_rms * 3f64.sqrt();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noisy: Vec<f32> = clean
        .iter()
        .map(|&s| s + rng.random_range(-a..a) as f32)
        .collect();
    let mut pipeline = CapturePipeline::new(16_000, 1, &SegmentMode::default(), 0.0).unwrap();
    let mut events = Vec::new();
    for block in noisy.chunks(160) {
        pipeline.push(block, &mut events);
    }
    pipeline.finish(&mut events);
    events
        .into_iter()
        .filter_map(|e| match e {
            CaptureEvent::Speech(VadEvent::Utterance(u)) => Some(Found {
                onset: u.onset,
                end: u.end,
                covers: (u.start, u.start + u.samples.len() as f64 / 16_000.0),
            }),
            _ => None,
        })
        .collect()
}

/// At 20 dB and 15 dB SNR, three noise seeds each: all five phrases found, nothing else; onsets
/// within 60 ms of the known positions (measured up to +43 ms: the backward hysteresis keeps the
/// soft "n" of "no"); ends within 250 ms (a soft final consonant, like the "t" of "perfect" after
/// its closure, sinks into the noise: measured up to -218 ms at 15 dB), and the samples handed on
/// (pre-roll and hangover included) still cover the whole phrase.
#[test]
fn phrases_are_found_in_moderate_noise() {
    for snr in [20.0, 15.0] {
        for seed in 0..3 {
            let found = detect_with_noise(snr, seed);
            assert_eq!(found.len(), 5, "{snr} dB seed {seed}");
            for (f, (known_onset, known_end)) in found.iter().zip(known_segments()) {
                let (onset_err, end_err) = (f.onset - known_onset, f.end - known_end);
                eprintln!("{snr} dB seed {seed}: onset {onset_err:+.3} end {end_err:+.3}");
                assert!(
                    onset_err.abs() <= 0.06,
                    "{snr} dB seed {seed}: onset {onset_err:+.3}"
                );
                assert!(
                    end_err.abs() <= 0.25,
                    "{snr} dB seed {seed}: end {end_err:+.3}"
                );
                assert!(f.covers.0 <= known_onset && f.covers.1 >= known_end);
            }
        }
    }
}

/// At 5 dB the noise is nearly as loud as speech: the detector misses phrases (measured: 1-2 of
/// 5 found) but must not invent any: every utterance found overlaps a known phrase.
#[test]
fn heavy_noise_makes_no_phantom_utterances() {
    let known = known_segments();
    for seed in 0..3 {
        let found = detect_with_noise(5.0, seed);
        eprintln!("5 dB seed {seed}: {} of 5 found", found.len());
        for f in &found {
            assert!(
                known.iter().any(|(o, e)| f.onset < *e && f.end > *o),
                "phantom utterance {}-{}",
                f.onset,
                f.end
            );
        }
    }
}
