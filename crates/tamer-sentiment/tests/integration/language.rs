//! Texts in another language are told apart from English feedback, the warning `tamer-lab
//! score` prints beside a score the English model cannot give meaningfully.
use std::path::Path;

use tamer_sentiment::language::other_language;

fn repo(path: &str) -> String {
    let full = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path);
    std::fs::read_to_string(&full).unwrap_or_else(|e| panic!("{}: {e}", full.display()))
}

/// Every English text the project holds that a teacher says: the simulated teacher's
/// phrases and the labelled advice phrases of both environments.
fn english_texts() -> Vec<String> {
    let bank: serde_json::Value =
        serde_json::from_str(&repo("crates/tamer-teacher/phrases.json")).unwrap();
    let mut texts: Vec<String> = bank["phrases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["text"].as_str().unwrap().to_owned())
        .collect();
    for set in ["dev", "heldout"] {
        for env in ["mountain-car", "reach"] {
            let tsv = repo(&format!("assets/advice/{set}/{env}.tsv"));
            texts.extend(
                tsv.lines()
                    .skip(1)
                    .filter_map(|l| l.split('\t').next())
                    .map(str::to_owned),
            );
        }
    }
    texts
}

#[test]
fn feedback_in_other_languages_is_named_and_english_feedback_is_not() {
    let foreign = [
        ("schlecht, falsch", "German"),
        ("nein, das ist falsch", "German"),
        ("sehr gut", "German"),
        ("gut gemacht", "German"),
        ("très bien", "French"),
        ("non, pas comme ça", "French"),
        ("muy mal", "Spanish"),
        ("no, así no", "Spanish"),
    ];
    for (text, language) in foreign {
        assert_eq!(other_language(text).as_deref(), Some(language), "{text}");
    }
    let english = english_texts();
    assert!(english.len() > 1000, "{} texts", english.len());
    let flagged: Vec<(&String, String)> = english
        .iter()
        .filter_map(|t| other_language(t).map(|l| (t, l)))
        .collect();
    eprintln!(
        "{} of {} English texts flagged: {flagged:?}",
        flagged.len(),
        english.len()
    );
    // At most 1 in 100 English phrases gets the warning (it never changes a score).
    assert!(100 * flagged.len() <= english.len(), "{flagged:?}");
}
