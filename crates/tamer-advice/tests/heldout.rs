//! The advice targets on the held-out sets (`assets/advice/heldout/`, written apart from the
//! vocabularies and never tuned on), on the development sets the vocabularies were corrected
//! with (`assets/advice/dev/`), and on the simulated teacher's evaluative phrases.

use std::path::Path;
use tamer_advice::{AdviceVocabulary, LabelledPhrase, read_labelled, score_labelled};
use tamer_env::EnvKind;

fn repo(path: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

fn report(env: EnvKind, set: &[LabelledPhrase]) -> tamer_advice::Score {
    let vocabulary = AdviceVocabulary::builtin(env);
    let score = score_labelled(&vocabulary, set).unwrap();
    for (text, label, got) in &score.misses {
        eprintln!("{env}: \"{text}\" is {label:?}, read as {got:?}");
    }
    eprintln!(
        "{env}: advice {}/{} understood, {}/{} without advice read as none",
        score.advice.1, score.advice.0, score.none.1, score.none.0
    );
    score
}

#[test]
fn at_least_95_percent_of_the_held_out_advice_is_understood_in_both_environments() {
    let mut failures = Vec::new();
    for (env, folder) in EnvKind::ALL
        .into_iter()
        .flat_map(|env| [(env, "dev"), (env, "heldout")])
    {
        let set = read_labelled(&repo(&format!("assets/advice/{folder}/{env}.tsv"))).unwrap();
        let score = report(env, &set);
        // At least 200 advice phrases, and some without advice, per environment.
        let met = score.advice.0 >= 200
            && score.none.0 >= 30
            && score.advice_accuracy() >= 0.95
            && score.none_accuracy() >= 0.90;
        if !met {
            failures.push(format!(
                "{folder}/{env}: advice {:?}, none {:?}",
                score.advice, score.none
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

#[test]
fn at_least_98_percent_of_the_evaluative_teacher_phrases_give_no_advice() {
    let mut set = Vec::new();
    let bank: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(repo("crates/tamer-teacher/phrases.json")).unwrap(),
    )
    .unwrap();
    for p in bank["phrases"].as_array().unwrap() {
        if p.get("advice").is_none() {
            set.push(LabelledPhrase {
                text: p["text"].as_str().unwrap().to_owned(),
                action: None,
            });
        }
    }
    assert!(set.len() >= 20, "{}", set.len());
    for env in EnvKind::ALL {
        let score = report(env, &set);
        assert!(score.none_accuracy() >= 0.98, "{env}: {:?}", score.none);
    }
}
