//! End to end: `models status`, `transcribe`, `listen --replay` and their errors, on the
//! installed models (`tamer-lab models install`, which the test script runs first).
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;
use tamer_models::{INSTALL_HINT, ModelsDir};
use tamer_speech::wer;

fn tamer_lab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("tamer-lab runs")
}

fn stdout(output: &Output) -> String {
    String::from_utf8_lossy(&output.stdout).into_owned()
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// The installed models dir (the same resolution as the program's), or a failure naming the fix.
fn models() -> ModelsDir {
    let dir = ModelsDir::resolve(None);
    assert!(
        dir.whisper_ggml().exists(),
        "no Whisper model in {}: {INSTALL_HINT}",
        dir.root().display()
    );
    dir
}

fn fixtures() -> Vec<Value> {
    let text = std::fs::read_to_string("assets/audio/fixtures.json").unwrap();
    let list: Value = serde_json::from_str(&text).unwrap();
    list["fixtures"].as_array().unwrap().clone()
}

fn json_lines(output: &Output) -> Vec<Value> {
    stdout(output)
        .lines()
        .map(|line| serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}")))
        .collect()
}

#[test]
fn installed_models_verify() {
    let dir = models();
    let output = tamer_lab(&[
        "models",
        "status",
        "--models-dir",
        dir.root().to_str().unwrap(),
    ]);
    assert!(
        output.status.success(),
        "{}{}",
        stdout(&output),
        stderr(&output)
    );
    // One converted Whisper model, three encoder files, four rated sentence sets.
    assert!(
        stdout(&output).contains("all 8 files verify"),
        "{}",
        stdout(&output)
    );

    let again = tamer_lab(&[
        "models",
        "install",
        "--models-dir",
        dir.root().to_str().unwrap(),
    ]);
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(
        stdout(&again).contains("already installed"),
        "{}",
        stdout(&again)
    );
}

#[test]
fn at_least_90_percent_of_the_phrase_fixtures_are_word_exact() {
    models();
    let phrases: Vec<Value> = fixtures()
        .into_iter()
        .filter(|f| f["kind"] == "phrase")
        .collect();
    let mut args = vec!["transcribe".to_string(), "--json".to_string()];
    args.extend(
        phrases
            .iter()
            .map(|f| format!("assets/audio/{}", f["file"].as_str().unwrap())),
    );
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let output = tamer_lab(&args);
    assert!(output.status.success(), "{}", stderr(&output));
    let results = json_lines(&output);
    assert_eq!(results.len(), phrases.len());
    let exact = phrases
        .iter()
        .zip(&results)
        .filter(|(fixture, result)| {
            wer::word_exact(
                fixture["transcript"].as_str().unwrap(),
                result["transcript"].as_str().unwrap(),
            )
        })
        .count();
    // 18 phrases: at least 17 (94%) must come out word for word.
    assert!(
        exact * 10 >= phrases.len() * 9,
        "only {exact}/{} word-exact: {results:#?}",
        phrases.len()
    );
}

#[test]
fn recorded_human_speech_has_a_word_error_rate_below_10_percent() {
    models();
    let list = std::fs::read_to_string("assets/speech/human/transcripts.tsv").unwrap();
    let clips: Vec<(String, String)> = list
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let (file, text) = l.split_once('\t').unwrap();
            (format!("assets/speech/human/{file}"), text.to_string())
        })
        .collect();
    assert_eq!(clips.len(), 10);
    let mut args = vec!["transcribe", "--json"];
    args.extend(clips.iter().map(|(file, _)| file.as_str()));
    let output = tamer_lab(&args);
    assert!(output.status.success(), "{}", stderr(&output));
    let results = json_lines(&output);
    let (errors, words) = clips
        .iter()
        .zip(&results)
        .fold((0, 0), |(e, w), ((_, reference), r)| {
            let (de, dw) = wer::errors(reference, r["transcript"].as_str().unwrap());
            (e + de, w + dw)
        });
    assert_eq!(words, 92, "the references have 92 words");
    assert!(
        errors * 10 < words,
        "WER {errors}/{words} is 10% or more: {results:#?}"
    );
}

#[test]
fn replayed_speech_becomes_feedback_at_each_onset_with_the_right_sign() {
    models();
    let output = tamer_lab(&[
        "listen",
        "--replay",
        "assets/audio/multi_utterance.wav",
        "--json",
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let events = json_lines(&output);
    let multi = fixtures()
        .into_iter()
        .find(|f| f["kind"] == "multi")
        .unwrap();
    let segments = multi["segments"].as_array().unwrap();
    assert_eq!(events.len(), segments.len(), "{events:#?}");
    for (event, segment) in events.iter().zip(segments) {
        let onset = event["onset"].as_f64().unwrap();
        let expected_onset = segment["onset_s"].as_f64().unwrap();
        assert!(
            (onset - expected_onset).abs() < 0.15,
            "onset {onset} vs {expected_onset}"
        );
        assert!(event["end"].as_f64().unwrap() > onset);
        let sign = segment["expected_sign"].as_i64().unwrap();
        let score = event["score"].as_f64().unwrap();
        assert!((-2.0..=2.0).contains(&score));
        if sign != 0 {
            assert_eq!(score.signum() as i64, sign, "{event}");
        }
        assert!(wer::word_exact(
            segment["transcript"].as_str().unwrap(),
            event["transcript"].as_str().unwrap()
        ));
        assert!(event["latency"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn silence_and_noise_alone_give_no_feedback() {
    models();
    for file in ["assets/audio/silence.wav", "assets/audio/noise_only.wav"] {
        let output = tamer_lab(&["listen", "--replay", file, "--json"]);
        assert!(output.status.success(), "{file}: {}", stderr(&output));
        assert_eq!(stdout(&output), "", "{file} gave feedback");
    }
}

/// `seconds` of 16 kHz white noise at `amplitude` (a fixed xorshift sequence), or silence.
fn synthetic_clip(seconds: f64, amplitude: f32) -> Vec<f32> {
    let mut state: u32 = 0x9E37_79B9;
    (0..(seconds * 16_000.0) as usize)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            amplitude * (state as f32 / u32::MAX as f32 * 2.0 - 1.0)
        })
        .collect()
}

fn write_wav(path: &Path, samples: &[f32]) {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 16_000,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut writer = hound::WavWriter::create(path, spec).unwrap();
    for &x in samples {
        writer.write_sample((x * i16::MAX as f32) as i16).unwrap();
    }
    writer.finalize().unwrap();
}

/// What Whisper writes for audio with no words in it (its prompt's words for white noise,
/// "you" or "you you ..." for silence) is dropped: `transcribe` reports no words and says
/// which test caught it, and the pipeline a push-to-talk session hands the whole held
/// segment to (no voice detector in front) gives no feedback.
#[test]
fn whisper_hallucinations_on_noise_and_silence_give_no_words() {
    let models = models();
    let dir = tempfile::tempdir().unwrap();
    let clips = [
        ("noise.wav", synthetic_clip(5.0, 0.3)),
        ("quiet_noise.wav", synthetic_clip(8.0, 0.02)),
        ("silence.wav", synthetic_clip(25.0, 0.0)),
    ];
    let mut args = vec!["transcribe".to_owned(), "--json".to_owned()];
    for (name, samples) in &clips {
        let path = dir.path().join(name);
        write_wav(&path, samples);
        args.push(path.to_str().unwrap().to_owned());
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let output = tamer_lab(&args);
    assert!(output.status.success(), "{}", stderr(&output));
    let records = json_lines(&output);
    assert_eq!(records.len(), clips.len());
    for record in &records {
        eprintln!("{record}");
    }
    for record in &records {
        assert_eq!(record["transcript"], "", "{record}");
    }
    let mut pipeline = tamer_speech::SpeechPipeline::installed(
        &models,
        tamer_speech::TranscriberConfig::default(),
    )
    .unwrap();
    for (name, samples) in &clips {
        let heard = pipeline.feedback_for(samples, 0.0, 1.0).unwrap();
        assert!(heard.is_none(), "{name}: {heard:?}");
    }
}

#[test]
fn bad_audio_files_are_named_in_the_error() {
    models();
    let dir = tempfile::tempdir().unwrap();
    let not_wav = dir.path().join("notes.wav");
    std::fs::write(&not_wav, "this is text, not audio").unwrap();
    let empty = dir.path().join("empty.wav");
    std::fs::write(&empty, "").unwrap();
    let missing = dir.path().join("missing.wav");
    for file in [&not_wav, &empty, &missing] {
        let output = tamer_lab(&["transcribe", file.to_str().unwrap()]);
        assert!(!output.status.success());
        let message = stderr(&output);
        assert!(message.contains(file.to_str().unwrap()), "{message}");
    }
}

fn assert_install_hint(models_dir: &Path) {
    let output = tamer_lab(&[
        "transcribe",
        "--models-dir",
        models_dir.to_str().unwrap(),
        "assets/audio/good_job.wav",
    ]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(message.contains("tamer-lab models install"), "{message}");
    assert!(!message.contains("panicked"), "{message}");
}

#[test]
fn a_missing_or_corrupt_model_says_to_run_the_install() {
    let installed = models();
    let dir = tempfile::tempdir().unwrap();
    assert_install_hint(dir.path());

    // Garbage that is not a ggml file, then a real model cut short.
    let corrupt = ModelsDir::at(dir.path());
    let path: PathBuf = corrupt.whisper_ggml();
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(&path, vec![7u8; 4096]).unwrap();
    assert_install_hint(dir.path());
    let real = std::fs::read(installed.whisper_ggml()).unwrap();
    std::fs::write(&path, &real[..real.len() / 3]).unwrap();
    assert_install_hint(dir.path());
}

#[test]
fn weights_damaged_in_place_are_refused_by_their_sha256_before_any_session() {
    let installed = models();
    let dir = tempfile::tempdir().unwrap();
    let copy = ModelsDir::at(dir.path());
    std::fs::copy(installed.manifest(), copy.manifest()).unwrap();
    let path = copy.whisper_ggml();
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let real = std::fs::read(installed.whisper_ggml()).unwrap();
    // 4 KiB flipped mid-file: the size is right and whisper.cpp would load it.
    let mut damaged = real.clone();
    let middle = damaged.len() / 2;
    for byte in &mut damaged[middle..middle + 4096] {
        *byte ^= 0xFF;
    }
    std::fs::write(&path, &damaged).unwrap();
    let transcribe = || {
        tamer_lab(&[
            "transcribe",
            "--models-dir",
            dir.path().to_str().unwrap(),
            "assets/audio/good_job.wav",
        ])
    };
    let output = transcribe();
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains("is damaged") && message.contains("sha256"),
        "{message}"
    );
    assert!(message.contains(path.to_str().unwrap()), "{message}");
    assert_eq!(message.matches(INSTALL_HINT).count(), 1, "{message}");
    // Intact again: accepted, and remembered by size and modification time.
    std::fs::write(&path, &real).unwrap();
    let output = transcribe();
    assert!(output.status.success(), "{}", stderr(&output));
    let cache = std::fs::read_to_string(dir.path().join("cache/verified.json")).unwrap();
    assert!(cache.contains("whisper/ggml-tiny.en.bin"), "{cache}");
}

#[test]
fn install_without_pip_names_the_missing_tool() {
    let dir = tempfile::tempdir().unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args([
            "models",
            "install",
            "--models-dir",
            dir.path().to_str().unwrap(),
        ])
        .env("TAMER_LAB_PIP", "/nonexistent/pip")
        .output()
        .unwrap();
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(message.contains("pip was not found"), "{message}");
    assert!(message.contains("/nonexistent/pip"), "{message}");
}

/// A value transcribed at the pause that ends an utterance is the one its close returns,
/// without transcribing again; a pause that speech went on after is not. On the phrase
/// fixtures and the five phrases of `multi_utterance.wav`, replayed through the detector,
/// every utterance closes with a pause, and the close returns the speculated value itself
/// (its wall-clock `latency` included, which a second transcription would not repeat).
/// Whisper's temperature fallback samples at random, so equal values mean the same run.
#[test]
fn the_close_takes_the_value_speculated_at_its_pause() {
    use tamer_audio::VadEvent;
    let models = models();
    let mut pipeline = tamer_speech::SpeechPipeline::installed(
        &models,
        tamer_speech::TranscriberConfig::default(),
    )
    .unwrap();
    let files: Vec<String> = fixtures()
        .iter()
        .filter(|f| f["kind"] == "phrase" || f["kind"] == "multi")
        .map(|f| format!("assets/audio/{}", f["file"].as_str().unwrap()))
        .collect();
    let mut closed = 0;
    for file in &files {
        let replay =
            tamer_audio::replay_wav(file, 0.0, &tamer_audio::SegmentMode::default()).unwrap();
        let mut speculated = None;
        for event in replay.filter_map(tamer_audio::CaptureEvent::into_speech) {
            match event {
                VadEvent::Paused(paused) => speculated = Some(pipeline.speculate(&paused).unwrap()),
                VadEvent::Utterance(u) => {
                    assert!(u.pause.is_some(), "{file}: {u:?} closed without a pause");
                    let value = pipeline.feedback(&u).unwrap();
                    assert_eq!(Some(value), speculated.take(), "{file}");
                    closed += 1;
                }
                VadEvent::SpeechStarted { .. } | VadEvent::Resumed { .. } => {}
            }
        }
    }
    // 18 phrase fixtures and the 5 phrases of the multi-utterance clip.
    assert!(closed >= 23, "{closed} utterances closed");

    // "Great, keep going" pauses at its comma: the value speculated there is not the
    // utterance's, which is transcribed at the close with all three words.
    let events: Vec<VadEvent> = tamer_audio::replay_wav(
        "assets/audio/great_keep_going.wav",
        0.0,
        &tamer_audio::SegmentMode::default(),
    )
    .unwrap()
    .filter_map(tamer_audio::CaptureEvent::into_speech)
    .collect();
    let pauses: Vec<&tamer_audio::Utterance> = events
        .iter()
        .filter_map(|e| match e {
            VadEvent::Paused(p) => Some(p),
            _ => None,
        })
        .collect();
    let Some(VadEvent::Utterance(u)) = events.last() else {
        panic!("{events:?}")
    };
    assert!(pauses.len() >= 2, "{pauses:?}");
    let at_comma = pipeline.speculate(pauses[0]).unwrap();
    let value = pipeline.feedback(u).unwrap().expect("words");
    assert_ne!(Some(&value), at_comma.as_ref());
    assert!(
        wer::word_exact("great, keep going", &value.transcript),
        "{value:?}"
    );
}
