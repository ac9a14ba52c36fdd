//! A whole headless four-condition session with the committed recorded speech, through the
//! real voice activity detector, Whisper and the sentiment model, checked from its log.
//!
//! Needs the speech models (`tamer-lab models install`; found like every command finds
//! them: $TAMER_LAB_MODELS_DIR, else the user cache dir). Without them the run fails with
//! the install hint.
use crate::study_common;
use study_common::*;

/// P03 under the Williams square gets row 3 of 0 1 3 2 / 1 2 0 3 / 2 3 1 0 / 3 0 2 1 over
/// (deep-tamer, deep-tamer-pauses, nlp, nlp-pauses).
const P03_ORDER: [&str; 4] = ["nlp", "nlp-pauses", "deep-tamer-pauses", "deep-tamer"];

#[test]
fn a_headless_session_follows_the_plan_pauses_exactly_and_scores_speech() {
    let dir = tempfile::tempdir().unwrap();
    let protocol = short_protocol(dir.path(), 100, serde_json::json!({"minutes": 0.5}), 3, &[]);
    let script = serde_json::json!({
        "screen_seconds": 1.0,
        "scoring_seconds": 0.1,
        "answers": {"sus": sus(4)},
        "answers_after": {"nlp": {"sus": sus(3)}, "nlp-pauses": {"sus": sus(5)},
                          "deep-tamer": {"sus": sus(2)}},
        "blocks": {
            "nlp": {"events": [{"at": 2.0, "wav": clip("good_job.wav")},
                               {"at": 8.0, "wav": clip("no_wrong_way.wav")}]},
            "nlp-pauses": {"events": [{"at": 2.0, "wav": clip("perfect.wav")},
                                      {"at": 8.0, "wav": clip("terrible.wav")}]},
            "deep-tamer-pauses": {"events": [{"at": 3.0, "key": "ArrowUp"},
                                             {"at": 4.0, "key": "ArrowDown"},
                                             {"at": 10.0, "key": "PageUp"}]},
            "deep-tamer": {"events": [{"at": 3.0, "key": "ArrowUp"},
                                      {"at": 3.5, "key": "ArrowDown"}]}
        }
    });
    let script_path = dir.path().join("script.json");
    std::fs::write(&script_path, script.to_string()).unwrap();
    let data = dir.path().join("data");
    let mut args = headless_args(
        "run",
        protocol.to_str().unwrap(),
        data.to_str().unwrap(),
        script_path.to_str().unwrap(),
        "P03",
    );
    args.push("--json");
    let stdout = tamer_lab_ok(&args);
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(summary["outcome"], "finished", "{summary}");
    let log = log_lines(&data.join("short/P03/session.jsonl"));
    let seqs: Vec<u64> = log.iter().map(|r| r["seq"].as_u64().unwrap()).collect();
    assert_eq!(seqs, (0..log.len() as u64).collect::<Vec<_>>());

    // The four conditions in the planned order.
    assert_eq!(
        events(&log, "session_started")[0]["order"],
        serde_json::json!(P03_ORDER)
    );
    // Provenance: this build, the learner of each condition, the installed models' hashes
    // as the manifest has them, and the script's recordings as the audio input.
    let provenance = &events(&log, "session_started")[0]["provenance"];
    assert_eq!(
        provenance["build"]["version"],
        env!("CARGO_PKG_VERSION"),
        "{provenance}"
    );
    if std::path::Path::new(ROOT).join(".git").exists() {
        let commit = provenance["build"]["git_commit"].as_str().unwrap();
        assert!(
            commit.len() == 40 && commit.chars().all(|c| c.is_ascii_hexdigit()),
            "{commit}"
        );
    }
    let learners: Vec<&String> = provenance["learner"].as_object().unwrap().keys().collect();
    let mut planned = P03_ORDER.to_vec();
    planned.sort_unstable();
    assert_eq!(learners, planned);
    let manifest =
        tamer_models::manifest::Manifest::read(&tamer_models::ModelsDir::resolve(None)).unwrap();
    let recorded = provenance["models"].as_object().unwrap();
    assert_eq!(recorded.len(), manifest.files.len());
    for (file, entry) in &manifest.files {
        assert_eq!(recorded[file], entry.sha256.as_str(), "{file}");
    }
    assert_eq!(provenance["audio"]["sample_rate"], 16_000);
    let started_at = provenance["started_at"].as_str().unwrap();
    assert!(
        started_at.len() == 24 && started_at.ends_with('Z') && &started_at[10..11] == "T",
        "{started_at}"
    );
    let trained: Vec<&str> = events(&log, "stage_started")
        .iter()
        .filter_map(|r| r["name"].as_str().unwrap().strip_prefix("training "))
        .collect();
    assert_eq!(trained, P03_ORDER);

    // Split the log into the four training blocks (from stage start to training end).
    let blocks: Vec<&[serde_json::Value]> = {
        let mut out = Vec::new();
        let mut start = None;
        for (i, r) in log.iter().enumerate() {
            if r["event"] == "stage_started" && r["name"].as_str().unwrap().starts_with("training ")
            {
                start = Some(i);
            }
            if r["event"] == "training_ended" {
                out.push(&log[start.take().unwrap()..=i]);
            }
        }
        out
    };
    assert_eq!(blocks.len(), 4);
    let step_times = |b: &[serde_json::Value]| -> Vec<f64> {
        events(b, "env_step")
            .iter()
            .map(|r| f(&r["time"]))
            .collect()
    };
    let steps_at_or_before =
        |b: &[serde_json::Value], t: f64| step_times(b).iter().filter(|&&s| s <= t).count() as u64;

    // Speech: transcript, sign, credit (the 10 steps shown up to the onset) and halts.
    let expect = [
        ("nlp", [("good", 1.0), ("wrong", -1.0)]),
        ("nlp-pauses", [("perfect", 1.0), ("terrible", -1.0)]),
    ];
    for (b, (condition, utterances)) in blocks[..2].iter().zip(expect) {
        let t0 = f(&b[0]["time"]);
        let started = events(b, "speech_started");
        let scored = events(b, "utterance_scored");
        let feedback = events(b, "feedback");
        assert_eq!(
            (started.len(), scored.len(), feedback.len()),
            (2, 2, 2),
            "{condition}"
        );
        for (k, (word, sign)) in utterances.iter().enumerate() {
            let transcript = scored[k]["transcript"].as_str().unwrap().to_lowercase();
            assert!(transcript.contains(word), "{condition}: {transcript:?}");
            let score = f(&scored[k]["score"]);
            assert_eq!(
                score.signum(),
                *sign,
                "{condition}: {transcript:?} scored {score}"
            );
            // The clip starts 2 s (8 s) into the block; its speech 0.25 s into the file.
            let onset = f(&scored[k]["onset"]);
            let planned = t0 + [2.0, 8.0][k] + 0.25;
            assert!(
                (onset - planned).abs() < 0.05,
                "{condition}: onset {onset} vs {planned}"
            );
            let detected = f(&started[k]["time"]);
            assert!(
                (0.0..=0.15).contains(&(detected - onset)),
                "{detected} {onset}"
            );
            let fb = feedback[k];
            assert_eq!(fb["source"], "speech");
            assert_eq!(f(&fb["feedback_time"]), onset);
            assert_eq!(f(&fb["value"]), score.clamp(-2.0, 2.0));
            assert_eq!(fb["transcript"], scored[k]["transcript"]);
            let shown = steps_at_or_before(b, onset);
            assert_eq!(fb["credited_pairs"].as_u64().unwrap(), shown.min(10));
            assert!(shown >= 20, "{shown} steps before {onset}");
            // Scoring (0.1 s, scoring_seconds) begins at the pause the detector reports
            // 0.1 s after the speech ends. Each transcript is a finished sentence, so its
            // turn ends once 0.3 s of silence (`end_turn_silence_s`) has passed, not at the
            // detector's close 0.5 s (its hangover) after the end. The comma of "no, wrong
            // way" (0.2 s) does not end a turn.
            let arrived = f(&scored[k]["time"]);
            let after_end = arrived - f(&scored[k]["end"]);
            assert!(
                (after_end - 0.3).abs() < 1e-6,
                "scored {after_end} s after the end"
            );
            let between = step_times(b)
                .into_iter()
                .filter(|&s| s > detected && s < arrived)
                .count();
            if condition == "nlp-pauses" {
                assert_eq!(
                    between, 0,
                    "a step between onset {detected} and scoring {arrived}"
                );
            } else {
                // About 0.5 s of speech after the detection and the 0.3 s of silence, at 10
                // steps a second.
                assert!(between >= 6, "nlp keeps stepping while speaking: {between}");
            }
        }
    }
    let halts = events(blocks[1], "halted");
    assert_eq!(halts.len(), 2);
    assert!(halts.iter().all(|h| h["reason"] == "speaking"));

    // Keys: with pauses nothing moves for 2 s after each key (the second key, inside the
    // first pause, restarts it); without pauses stepping goes on.
    for (b, pauses) in [(blocks[2], true), (blocks[3], false)] {
        let keys = events(b, "feedback");
        assert_eq!(keys.len(), if pauses { 3 } else { 2 });
        for k in &keys {
            assert_eq!(k["source"], "key");
            let t = f(&k["time"]);
            assert_eq!(
                k["credited_pairs"].as_u64().unwrap(),
                steps_at_or_before(b, t).min(10)
            );
            let within = step_times(b)
                .into_iter()
                .filter(|&s| s > t && s < t + 2.0 - 1e-9)
                .count();
            if pauses {
                assert_eq!(within, 0, "a step within 2 s after the key at {t}");
            } else {
                assert!(within >= 19, "{within}");
            }
        }
        let values: Vec<f64> = keys.iter().map(|k| f(&k["value"])).collect();
        assert_eq!(
            values,
            if pauses {
                vec![1.0, -1.0, 2.0]
            } else {
                vec![1.0, -1.0]
            }
        );
    }

    // SUS after each condition: (level - 1) * 25 from the script's answers.
    let sus: Vec<(String, f64)> = events(&log, "questionnaire")
        .iter()
        .map(|r| {
            (
                r["condition"].as_str().unwrap().to_owned(),
                f(&r["scores"]["values"]["sus"]),
            )
        })
        .collect();
    let want: Vec<(String, f64)> = [
        ("nlp", 50.0),
        ("nlp-pauses", 100.0),
        ("deep-tamer-pauses", 75.0),
        ("deep-tamer", 25.0),
    ]
    .map(|(c, s)| (c.to_owned(), s))
    .to_vec();
    assert_eq!(sus, want);

    // Evaluations: 3 greedy 100-step episodes each, in order; the score is their mean.
    let evals = events(&log, "evaluation");
    let order: Vec<&str> = evals
        .iter()
        .map(|e| e["condition"].as_str().unwrap())
        .collect();
    assert_eq!(order, P03_ORDER);
    for e in &evals {
        let returns: Vec<f64> = e["returns"].as_array().unwrap().iter().map(f).collect();
        assert_eq!(returns.len(), 3);
        assert!(
            returns.iter().all(|r| (-100.0..=-1.0).contains(r)),
            "{returns:?}"
        );
        let mean = returns.iter().sum::<f64>() / 3.0;
        assert!((f(&e["mean_return"]) - mean).abs() < 1e-9);
    }
    // Training ran for its 30 s budget (feedback pauses included) in every condition.
    for t in events(&log, "training_ended") {
        assert_eq!(t["reason"], "minutes");
        assert!((30.0..30.2).contains(&f(&t["seconds"])), "{t}");
    }

    // The export the analysis reads: one outcome row per condition, one feedback row per
    // event, speech with its transcript and the oracle's verdict on the step it refers to.
    let export = dir.path().join("export");
    study_export_ok(&data, &export);
    let mut outcomes = csv::Reader::from_path(export.join("outcomes.csv")).unwrap();
    let rows: Vec<Vec<String>> = outcomes
        .records()
        .map(|r| r.unwrap().iter().take(5).map(str::to_owned).collect())
        .collect();
    let want: Vec<Vec<String>> = [
        ["P03", "mountain-car", "nlp", "1", "50"],
        ["P03", "mountain-car", "nlp-pauses", "2", "100"],
        ["P03", "mountain-car", "deep-tamer-pauses", "3", "75"],
        ["P03", "mountain-car", "deep-tamer", "4", "25"],
    ]
    .iter()
    .map(|r| r.map(str::to_owned).to_vec())
    .collect();
    assert_eq!(rows, want);
    // sessions.csv carries the provenance the log recorded.
    let mut sessions = csv::Reader::from_path(export.join("sessions.csv")).unwrap();
    let header = sessions.headers().unwrap().clone();
    let row = sessions.records().next().unwrap().unwrap();
    let cell = |name: &str| row[header.iter().position(|h| h == name).unwrap()].to_owned();
    assert_eq!(cell("tamer_lab_version"), env!("CARGO_PKG_VERSION"));
    assert_eq!(cell("started_at"), started_at);
    assert_eq!(cell("audio_sample_rate"), "16000");
    assert_eq!(cell("models").split(';').count(), manifest.files.len());
    let mut fb = csv::Reader::from_path(export.join("feedback.csv")).unwrap();
    let header = fb.headers().unwrap().clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let fb: Vec<csv::StringRecord> = fb.records().map(Result::unwrap).collect();
    assert_eq!(fb.len(), 4 + 5);
    let speech: Vec<&csv::StringRecord> = fb
        .iter()
        .filter(|r| &r[col("source")] == "speech")
        .collect();
    assert_eq!(speech.len(), 4);
    for r in &speech {
        assert!(!r[col("transcript")].is_empty());
        let oracle: f64 = r[col("oracle_value")].parse().unwrap();
        assert!((-2.0..=2.0).contains(&oracle));
    }
}
