//! Fuzzing the WAV reader ([`load_wav`] and [`replay_wav`]) with proptest, as ordinary tests.
//!
//! A study loads every recording a headless script names, and a lab's recordings come from
//! many tools, so the reader sees truncated downloads, files that are not WAV at all and
//! headers that other programs wrote wrongly. Whatever the bytes, it must return (no panic,
//! no hang, no allocation the size of a bogus header field) and either give finite audio or
//! an error that names the file. The inputs are arbitrary bytes, the committed recording
//! `assets/audio/good_job.wav` (cut to 0.1 s, and rewritten by hound as 44.1 kHz 24-bit
//! stereo and as 8 kHz float, so that the extensible and float headers are fuzzed too) with
//! random bytes of its header overwritten, its header's sample rate, channel count and
//! sample size set to arbitrary values, and the file cut short anywhere.
//!
//! Each property runs 256 cases by default (`PROPTEST_CASES` overrides, e.g. for a longer
//! fuzzing run); each finishes in about a second in a release build.

use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

use hound::{SampleFormat, WavSpec, WavWriter};
use proptest::prelude::*;
use tamer_audio::{AudioError, CaptureEvent, SegmentMode, load_wav, replay_wav};

/// Frames of the committed recording kept in the fuzzed files (0.1 s at 16 kHz).
const FRAMES: usize = 1600;

/// The sample rates a WAV file may declare.
const RATES: std::ops::RangeInclusive<u32> = tamer_audio::INPUT_RATES;

fn config(cases: u32) -> ProptestConfig {
    // `default()` reads the PROPTEST_* environment variables.
    let mut config = ProptestConfig::default();
    if std::env::var_os("PROPTEST_CASES").is_none() {
        config.cases = cases;
    }
    config.max_shrink_iters = 512;
    // A failure prints its minimal case, which is kept as a regular test.
    config.failure_persistence = None;
    config
}

/// Runs `f` on a thread of its own and fails (rather than hang the suite) if it takes
/// longer than 30 s; a panic in `f` is passed on.
fn bounded<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    let handle = std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    match rx.recv_timeout(Duration::from_secs(30)) {
        Ok(value) => value,
        Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => match handle.join() {
            Err(panic) => std::panic::resume_unwind(panic),
            Ok(()) => unreachable!("the thread sends before it ends"),
        },
        Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
            panic!("the WAV reader did not return within 30 s")
        }
    }
}

/// The first [`FRAMES`] samples of `assets/audio/good_job.wav` (16 kHz mono 16-bit).
fn speech() -> &'static [i16] {
    static SAMPLES: OnceLock<Vec<i16>> = OnceLock::new();
    SAMPLES.get_or_init(|| {
        let path =
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/audio/good_job.wav");
        let reader = hound::WavReader::open(path).unwrap();
        assert_eq!(reader.spec().sample_rate, 16_000);
        let samples: Vec<i16> = reader.into_samples().map(Result::unwrap).collect();
        // From the middle of the phrase, so the samples are not all silence.
        samples[samples.len() / 2..][..FRAMES].to_vec()
    })
}

/// The speech as a WAV file: 0 = 16 kHz mono 16-bit (the canonical 44-byte header),
/// 1 = 44.1 kHz stereo 24-bit (WAVE_FORMAT_EXTENSIBLE), 2 = 8 kHz mono 32-bit float.
fn base_wav(kind: usize) -> Vec<u8> {
    let (rate, channels, bits, format) = match kind {
        0 => (16_000, 1, 16, SampleFormat::Int),
        1 => (44_100, 2, 24, SampleFormat::Int),
        _ => (8_000, 1, 32, SampleFormat::Float),
    };
    let spec = WavSpec {
        channels,
        sample_rate: rate,
        bits_per_sample: bits,
        sample_format: format,
    };
    let mut bytes = Cursor::new(Vec::new());
    let mut writer = WavWriter::new(&mut bytes, spec).unwrap();
    for &s in speech() {
        for _ in 0..channels {
            match format {
                SampleFormat::Int if bits == 16 => writer.write_sample(s).unwrap(),
                SampleFormat::Int => writer.write_sample(i32::from(s) << 8).unwrap(),
                SampleFormat::Float => writer.write_sample(f32::from(s) / 32768.0).unwrap(),
            }
        }
    }
    writer.finalize().unwrap();
    bytes.into_inner()
}

/// Where the `fmt ` chunk's fields start in a file hound wrote (after `RIFF....WAVEfmt ....`).
const FMT: usize = 20;

/// Length of the header up to the samples: everything before the `data` chunk's payload.
fn header_len(wav: &[u8]) -> usize {
    wav.windows(4).position(|w| w == b"data").unwrap() + 8
}

fn put_u16(wav: &mut [u8], at: usize, v: u16) {
    wav[at..at + 2].copy_from_slice(&v.to_le_bytes());
}

fn put_u32(wav: &mut [u8], at: usize, v: u32) {
    wav[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

/// What both readers did with one file.
#[derive(Debug)]
struct Outcome {
    loaded: Result<(usize, u32, bool), AudioError>,
    replayed: Result<usize, AudioError>,
}

/// Writes `bytes` to a file and reads it with [`load_wav`] and [`replay_wav`] (running the
/// replay to its end), within the time bound.
fn read_both(bytes: Vec<u8>) -> (PathBuf, Outcome, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fuzzed clip.wav");
    std::fs::write(&path, &bytes).unwrap();
    let p = path.clone();
    let outcome = bounded(move || Outcome {
        loaded: load_wav(&p).map(|a| {
            let finite = a.samples.iter().all(|s| s.is_finite());
            (a.samples.len(), a.source_rate, finite)
        }),
        replayed: replay_wav(&p, 0.0, &SegmentMode::default())
            .map(|r| r.filter(|e| !matches!(e, CaptureEvent::Level(_))).count()),
    });
    (path, outcome, dir)
}

/// The checks every input must pass: both readers agree on whether the file is readable, what
/// loads is finite audio at a supported rate, and every error names the file.
fn check_outcome(path: &Path, outcome: &Outcome) -> Result<(), TestCaseError> {
    prop_assert_eq!(
        outcome.loaded.is_ok(),
        outcome.replayed.is_ok(),
        "load_wav and replay_wav disagree: {:?}",
        outcome
    );
    for err in [
        outcome.loaded.as_ref().err(),
        outcome.replayed.as_ref().err(),
    ]
    .into_iter()
    .flatten()
    {
        let text = err.to_string();
        prop_assert!(
            text.contains(&path.display().to_string()),
            "the error does not name the file: {}",
            text
        );
    }
    if let Ok((len, rate, finite)) = outcome.loaded {
        prop_assert!(len > 0 && finite, "{:?}", outcome);
        prop_assert!(RATES.contains(&rate), "loaded at {} Hz", rate);
    }
    Ok(())
}

/// Sample rates a header may declare: anything, biased to the edges of what is supported.
fn any_rate() -> impl Strategy<Value = u32> {
    prop_oneof![
        Just(0),
        Just(1),
        Just(u32::MAX),
        Just(u32::MAX / 2),
        Just(*RATES.start() - 1),
        Just(*RATES.start()),
        Just(*RATES.end()),
        Just(*RATES.end() + 1),
        RATES,
        any::<u32>(),
    ]
}

proptest! {
    #![proptest_config(config(256))]

    /// Bytes that are not a WAV file, with and without a RIFF/WAVE start, are an error
    /// naming the file.
    #[test]
    fn arbitrary_bytes_are_refused_naming_the_file(
        riff in any::<bool>(),
        bytes in proptest::collection::vec(any::<u8>(), 0..600),
    ) {
        let bytes = if riff {
            [b"RIFF".as_slice(), &bytes[..bytes.len().min(4)], b"WAVE", &bytes]
                .concat()
        } else {
            bytes
        };
        let (path, outcome, _dir) = read_both(bytes);
        check_outcome(&path, &outcome)?;
    }

    /// A committed recording with up to eight random bytes of its header overwritten loads
    /// or is refused, never panics, hangs or loads something not finite.
    #[test]
    fn a_recording_with_header_bytes_overwritten_loads_or_is_refused(
        kind in 0usize..3,
        pokes in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
    ) {
        let mut wav = base_wav(kind);
        let header = header_len(&wav);
        for (at, byte) in pokes {
            wav[at.index(header)] = byte;
        }
        let (path, outcome, _dir) = read_both(wav);
        check_outcome(&path, &outcome)?;
    }

    /// A header's sample rate, channel count, block size and sample size set to arbitrary
    /// values (the byte rate kept consistent with them, so that hound's own check does not
    /// stop them first): a rate outside what the reader supports is refused, saying so,
    /// and a supported one gives exactly the 16 kHz length the file's duration makes.
    #[test]
    fn arbitrary_header_fields_are_resampled_or_refused(
        kind in 0usize..3,
        rate in any_rate(),
        channels in prop::option::of(any::<u16>()),
        bits in prop::option::of(prop_oneof![Just(0u16), Just(8), Just(24), Just(32), any::<u16>()]),
        block_align in prop::option::of(any::<u16>()),
    ) {
        let mut wav = base_wav(kind);
        let fields_untouched = channels.is_none() && bits.is_none() && block_align.is_none();
        if let Some(c) = channels {
            put_u16(&mut wav, FMT + 2, c);
        }
        if let Some(b) = block_align {
            put_u16(&mut wav, FMT + 12, b);
        }
        if let Some(b) = bits {
            put_u16(&mut wav, FMT + 14, b);
        }
        let align = u16::from_le_bytes([wav[FMT + 12], wav[FMT + 13]]);
        put_u32(&mut wav, FMT + 4, rate);
        put_u32(&mut wav, FMT + 8, rate.wrapping_mul(u32::from(align)));
        let (path, outcome, _dir) = read_both(wav);
        check_outcome(&path, &outcome)?;
        let fits = u32::from(align).checked_mul(rate).is_some();
        if fields_untouched && fits && RATES.contains(&rate) {
            let (len, loaded_rate, _) = outcome.loaded.as_ref().expect("a supported rate loads");
            let expected = (FRAMES as f64 * 16_000.0 / f64::from(rate)).ceil() as usize;
            prop_assert_eq!((*len, *loaded_rate), (expected, rate));
        }
        if fields_untouched && fits && !RATES.contains(&rate) {
            let text = outcome.loaded.as_ref().unwrap_err().to_string();
            prop_assert!(text.contains("sample rate"), "{}", text);
        }
    }

    /// A recording cut short anywhere (a copy interrupted, a download broken off) is an
    /// `InvalidWav` error naming the file, and the whole file loads to its 16 kHz length.
    #[test]
    fn a_recording_cut_short_is_an_invalid_wav_naming_the_file(
        kind in 0usize..3,
        cut in any::<prop::sample::Index>(),
    ) {
        let wav = base_wav(kind);
        let full = wav.len();
        let (path, outcome, _dir) = read_both(wav[..cut.index(full)].to_vec());
        check_outcome(&path, &outcome)?;
        prop_assert!(
            matches!(&outcome.loaded, Err(AudioError::InvalidWav { path: p, .. }) if *p == path),
            "{:?}",
            outcome.loaded
        );
        let (_, whole, _dir) = read_both(wav);
        let rate = [16_000.0, 44_100.0, 8_000.0][kind];
        let expected = (FRAMES as f64 * 16_000.0 / rate).ceil() as usize;
        prop_assert_eq!(whole.loaded.unwrap().0, expected);
    }
}
