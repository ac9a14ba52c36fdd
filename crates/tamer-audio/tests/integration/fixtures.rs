//! The detector on the committed recordings (assets/audio, made by scripts/make-audio-fixtures.sh):
//! every phrase is found once, at its known position; silence and noise give nothing.

use std::path::PathBuf;

use tamer_audio::{CaptureEvent, SegmentMode, Utterance, VadEvent, load_wav, replay_wav};

/// Onset and end must be within this of the positions the script computed from sox's lengths.
const TOLERANCE_S: f64 = 0.1;
/// In files with a speech-to-noise ratio under 15 dB the soft last consonant ("bad mo*ve*") sinks
/// below the noise and the end is found up to one more frame group early (measured: -133 ms at
/// 11.4 dB); onsets keep the 100 ms tolerance.
const NOISY_END_TOLERANCE_S: f64 = 0.15;

fn audio_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/audio")
}

#[derive(serde::Deserialize)]
struct Index {
    sample_rate: u32,
    fixtures: Vec<Fixture>,
}

#[derive(serde::Deserialize)]
struct Fixture {
    file: String,
    kind: String,
    duration_s: f64,
    noise: Option<Noise>,
    segments: Vec<Segment>,
}

#[derive(serde::Deserialize)]
struct Noise {
    snr_db: Option<f64>,
}

#[derive(serde::Deserialize)]
struct Segment {
    onset_s: f64,
    end_s: f64,
}

fn index() -> Index {
    let path = audio_dir().join("fixtures.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// Replays a fixture starting at virtual time `start`; returns all speech events.
fn speech_events(file: &str, start: f64) -> Vec<VadEvent> {
    replay_wav(audio_dir().join(file), start, &SegmentMode::default())
        .unwrap()
        .filter_map(CaptureEvent::into_speech)
        .collect()
}

fn utterances(events: &[VadEvent]) -> Vec<&Utterance> {
    events
        .iter()
        .filter_map(|e| match e {
            VadEvent::Utterance(u) => Some(u),
            _ => None,
        })
        .collect()
}

/// Every SpeechStarted is followed by the Utterance with the same onset, and each SpeechStarted
/// arrives within 150 ms of its onset (long before the utterance ends). Between them come the
/// pauses the speech made, each after the last speech frame it follows, and a resumption after
/// each pause but the last; the utterance ends with the last pause (speech did not resume
/// after it).
fn check_pairing(events: &[VadEvent], file: &str) {
    let mut rest = events;
    while let Some((first, after)) = rest.split_first() {
        let VadEvent::SpeechStarted { onset, detected_at } = first else {
            panic!("{file}: events out of order: {rest:?}");
        };
        let pauses = after
            .iter()
            .take_while(|e| matches!(e, VadEvent::Paused(_) | VadEvent::Resumed { .. }))
            .count();
        let Some(VadEvent::Utterance(u)) = after.get(pauses) else {
            panic!("{file}: no utterance after the pauses: {after:?}");
        };
        let mut paused_at = None;
        for event in &after[..pauses] {
            match event {
                VadEvent::Paused(p) => {
                    assert_eq!(paused_at, None, "{file}: two pauses without speech between");
                    assert_eq!(p.onset, *onset, "{file}");
                    assert!(
                        p.emitted_at > p.end && p.emitted_at <= u.emitted_at,
                        "{file}: {p:?}"
                    );
                    paused_at = Some(p.emitted_at);
                }
                VadEvent::Resumed { detected_at, .. } => {
                    let at = paused_at.take().expect("a resumption follows a pause");
                    assert!(*detected_at > at, "{file}: resumed before the pause");
                }
                _ => unreachable!("counted above"),
            }
        }
        assert!(
            paused_at.is_some(),
            "{file}: the utterance ends with a pause"
        );
        if let Some(VadEvent::Paused(last)) = pauses.checked_sub(1).map(|i| &after[i]) {
            assert_eq!(
                u.pause, last.pause,
                "{file}: the utterance ends with its last pause"
            );
            assert_eq!(u.heard_samples(), &last.samples[..], "{file}");
        }
        assert_eq!(*onset, u.onset, "{file}");
        assert!(
            detected_at - onset <= 0.15,
            "{file}: onset reported {} s late",
            detected_at - onset
        );
        assert!(*detected_at < u.end, "{file}: onset reported after the end");
        rest = &after[pauses + 1..];
    }
}

#[test]
fn index_lists_existing_16k_mono_files() {
    let index = index();
    assert_eq!(index.sample_rate, 16_000);
    assert!(index.fixtures.len() >= 15);
    for f in &index.fixtures {
        let audio = load_wav(audio_dir().join(&f.file)).unwrap();
        assert_eq!(
            (audio.source_rate, audio.source_channels),
            (16_000, 1),
            "{}",
            f.file
        );
        assert!((audio.duration() - f.duration_s).abs() < 1e-3, "{}", f.file);
    }
}

#[test]
fn each_phrase_is_one_utterance_at_its_known_position() {
    for f in index()
        .fixtures
        .iter()
        .filter(|f| f.kind == "phrase" || f.kind == "multi")
    {
        let start = 100.0;
        let events = speech_events(&f.file, start);
        check_pairing(&events, &f.file);
        let found = utterances(&events);
        assert_eq!(found.len(), f.segments.len(), "{}: {events:?}", f.file);
        for (u, s) in found.iter().zip(&f.segments) {
            let onset_err = u.onset - start - s.onset_s;
            let end_err = u.end - start - s.end_s;
            eprintln!("{:32} onset {:+.3} end {:+.3}", f.file, onset_err, end_err);
            let snr = f
                .noise
                .as_ref()
                .and_then(|n| n.snr_db)
                .unwrap_or(f64::INFINITY);
            let end_tolerance = if snr < 15.0 {
                NOISY_END_TOLERANCE_S
            } else {
                TOLERANCE_S
            };
            assert!(
                onset_err.abs() <= TOLERANCE_S,
                "{}: onset off by {onset_err:.3} s",
                f.file
            );
            assert!(
                end_err.abs() <= end_tolerance,
                "{}: end off by {end_err:.3} s",
                f.file
            );
            // The samples handed to the transcriber cover the whole known phrase.
            let covered_until = u.start + u.samples.len() as f64 / 16_000.0;
            assert!(
                u.start <= start + s.onset_s && covered_until >= start + s.end_s,
                "{}",
                f.file
            );
        }
    }
}

#[test]
fn silence_and_noise_alone_give_no_event() {
    for f in index()
        .fixtures
        .iter()
        .filter(|f| f.kind == "silence" || f.kind == "noise")
    {
        let events = speech_events(&f.file, 0.0);
        assert!(events.is_empty(), "{}: {events:?}", f.file);
    }
}
