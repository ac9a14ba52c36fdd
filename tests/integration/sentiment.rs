//! `tamer-lab score` end to end, with the installed encoder and the shipped head.
//!
//! The tests that need the encoder find it through the models-dir resolution
//! (`TAMER_LAB_MODELS_DIR`, else the user cache dir) and fail with the install hint when it is
//! not there: run `tamer-lab models install` first.
use std::process::Command;

use tamer_models::ModelsDir;
use tamer_sentiment::data::{RATED_SETS, read_rated_set, split, subsample};
use tamer_sentiment::metrics::pearson;
use tamer_sentiment::{SentimentHead, SentimentScorer};

fn tamer_lab() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
}

fn installed_models() -> ModelsDir {
    let models = ModelsDir::resolve(None);
    assert!(
        models.encoder_dir().join("model.safetensors").is_file(),
        "no sentence encoder in {}: {}",
        models.root().display(),
        tamer_models::INSTALL_HINT
    );
    models
}

/// Short feedback written for this test, none of it in assets/sentiment/teacher_phrases.tsv,
/// with the sign a teacher means.
const FRESH_FEEDBACK: [(&str, f64); 36] = [
    ("nice work", 1.0),
    ("yes, well done", 1.0),
    ("that's really good", 1.0),
    ("great, keep it up", 1.0),
    ("lovely", 1.0),
    ("you did great", 1.0),
    ("excellent job", 1.0),
    ("good, that's right", 1.0),
    ("wow, nice move", 1.0),
    ("yes, exactly", 1.0),
    ("super job", 1.0),
    ("very well done", 1.0),
    ("great swing", 1.0),
    ("that was nice", 1.0),
    ("nicely played", 1.0),
    ("good one", 1.0),
    ("yes, right there", 1.0),
    ("great, now you've got it", 1.0),
    ("no, not there", -1.0),
    ("that's bad", -1.0),
    ("awful move", -1.0),
    ("no, stop that", -1.0),
    ("wrong again", -1.0),
    ("that's a terrible move", -1.0),
    ("no, go the other way", -1.0),
    ("that's totally wrong", -1.0),
    ("bad job", -1.0),
    ("you missed again", -1.0),
    ("not good at all", -1.0),
    ("horrible, stop", -1.0),
    ("no, that's wrong", -1.0),
    ("please no", -1.0),
    ("ugh, wrong way", -1.0),
    ("that was awful", -1.0),
    ("no, you're going the wrong way", -1.0),
    ("stop, that's wrong", -1.0),
];

/// The four examples of the issue.
const QUOTED: [(&str, f64); 4] = [
    ("good job", 1.0),
    ("no, wrong way", -1.0),
    ("perfect!", 1.0),
    ("terrible", -1.0),
];

#[test]
fn score_prints_one_json_object_per_text_with_the_right_signs() {
    installed_models();
    let texts: Vec<&str> = QUOTED
        .iter()
        .chain(&FRESH_FEEDBACK)
        .map(|(t, _)| *t)
        .collect();
    let output = tamer_lab()
        .arg("score")
        .arg("--json")
        .args(&texts)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    let lines: Vec<serde_json::Value> = String::from_utf8(output.stdout)
        .unwrap()
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect();
    assert_eq!(lines.len(), texts.len());
    let mut right = 0;
    for ((text, sign), line) in QUOTED.iter().chain(&FRESH_FEEDBACK).zip(&lines) {
        assert_eq!(line["text"], *text);
        let score = line["score"].as_f64().unwrap();
        assert!((-2.0..=2.0).contains(&score), "{text}: {score}");
        if QUOTED.iter().any(|(quoted, _)| quoted == text) {
            assert!(score * sign > 0.0, "{text:?} scored {score}");
        } else if score * sign > 0.0 {
            right += 1;
        } else {
            eprintln!("wrong sign: {text:?} scored {score:+.3}");
        }
    }
    let share = f64::from(right) / FRESH_FEEDBACK.len() as f64;
    eprintln!(
        "right sign on {right} of {} fresh phrases",
        FRESH_FEEDBACK.len()
    );
    assert!(
        share >= 0.9,
        "only {right} of {} fresh phrases got the right sign",
        FRESH_FEEDBACK.len()
    );
}

/// `tamer-lab score --json OPTIONS TEXTS`: one JSON object per text; the command must succeed.
fn score_json(options: &[&str], texts: &[&str]) -> Vec<serde_json::Value> {
    let output = tamer_lab()
        .args(["score", "--json"])
        .args(options)
        .args(texts)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8(output.stdout)
        .unwrap()
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect()
}

#[test]
fn empty_and_emoji_only_texts_get_no_score_and_say_why() {
    installed_models();
    let lines = score_json(&[], &["", "   ", "👎", "🙂👍", "good 👍"]);
    assert_eq!(lines.len(), 5);
    for line in &lines[..4] {
        assert!(line["score"].is_null(), "{line}");
        assert!(
            line["reason"].as_str().unwrap().contains("no word"),
            "{line}"
        );
    }
    // A known word beside an emoji is scored on the word.
    assert!(lines[4]["score"].as_f64().unwrap() > 0.0, "{}", lines[4]);
}

#[test]
fn the_shipped_head_correlates_with_held_out_human_ratings() {
    // The first 100 held-out sentences of each rated set, under the subsample and split the
    // head records, so none of them was trained on.
    let models = installed_models();
    let scorer = SentimentScorer::installed(&models).unwrap();
    let record = &SentimentHead::bundled().unwrap().training;
    let (mut scores, mut labels) = (Vec::new(), Vec::new());
    for (name, file) in RATED_SETS {
        let all = read_rated_set(&models.ratings_dir().join(file), name).unwrap();
        let set = match record.max_per_set {
            Some(max) => subsample(&all, max, record.seed),
            None => all,
        };
        let held_out = split(set.sentences.len(), record.test_fraction, record.seed).test;
        let texts: Vec<&str> = held_out
            .iter()
            .take(100)
            .map(|&i| set.sentences[i].text.as_str())
            .collect();
        for chunk in texts.chunks(20) {
            scores.extend(scorer.score_batch(chunk).unwrap());
        }
        labels.extend(held_out.iter().take(100).map(|&i| set.sentences[i].label));
    }
    let r = pearson(&scores, &labels);
    eprintln!(
        "Pearson r on {} held-out rated sentences: {r:.3}",
        labels.len()
    );
    assert!(r >= 0.6, "held-out Pearson r {r:.3} is below 0.6");
}

/// Runs `tamer-lab score` on the models in `models_dir`, which must fail; its stderr.
fn score_fails_with(models_dir: &std::path::Path) -> String {
    let output = tamer_lab()
        .args(["score", "--models-dir"])
        .arg(models_dir)
        .arg("good job")
        .output()
        .unwrap();
    assert!(!output.status.success());
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn a_missing_model_says_to_run_the_install() {
    let empty = tempfile::tempdir().unwrap();
    let stderr = score_fails_with(empty.path());
    assert!(
        stderr.contains("encoder/config.json is missing"),
        "{stderr}"
    );
    assert!(stderr.contains("tamer-lab models install"), "{stderr}");
}

#[test]
fn a_corrupt_model_says_to_run_the_install() {
    let dir = tempfile::tempdir().unwrap();
    let encoder = dir.path().join("encoder");
    std::fs::create_dir_all(&encoder).unwrap();
    std::fs::write(
        encoder.join("config.json"),
        r#"{"model_type": "bert", "hidden_size": 384, "max_position_embeddings": 512}"#,
    )
    .unwrap();
    std::fs::write(encoder.join("model.safetensors"), b"not a safetensors file").unwrap();
    std::fs::write(encoder.join("tokenizer.json"), b"{}").unwrap();
    let stderr = score_fails_with(dir.path());
    assert!(
        stderr.contains("model.safetensors is unreadable or corrupt"),
        "{stderr}"
    );
    assert!(stderr.contains("tamer-lab models install"), "{stderr}");
}

#[test]
fn score_with_an_environment_says_which_action_a_text_advises_and_scores_only_verdicts() {
    installed_models();
    let texts = ["go left", "no, go left!", "great job", "more to the right"];
    let lines = score_json(&["--env", "mountain-car"], &texts);
    assert_eq!(lines.len(), 4);
    let advice: Vec<Option<&str>> = lines.iter().map(|l| l["advice"].as_str()).collect();
    assert_eq!(
        advice,
        [
            Some("push_left"),
            Some("push_left"),
            None,
            Some("push_right")
        ]
    );
    // Advice alone is no verdict; "no, ..." is a negative one, "great job" a positive one.
    assert!(lines[0]["score"].is_null(), "{}", lines[0]);
    assert!(lines[1]["score"].as_f64().unwrap() < 0.0, "{}", lines[1]);
    assert!(lines[2]["score"].as_f64().unwrap() > 0.0, "{}", lines[2]);
    assert!(lines[3]["score"].is_null(), "{}", lines[3]);
}

#[test]
fn a_text_in_another_language_is_scored_with_a_warning_that_names_it() {
    installed_models();
    let lines = score_json(&[], &["schlecht, falsch", "good job"]);
    let warning = lines[0]["warning"].as_str().unwrap_or_default();
    assert!(
        warning.contains("German") && warning.contains("English"),
        "{}",
        lines[0]
    );
    assert!(lines[0]["score"].is_f64(), "{}", lines[0]);
    assert!(lines[1].get("warning").is_none(), "{}", lines[1]);
}
