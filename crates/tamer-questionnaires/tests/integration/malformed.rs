//! Broken instrument files are refused with the file and the field named.
use tamer_questionnaires::{Instrument, QuestionnaireError};

const GOOD: &str = r#"{
  "id": "tiny", "title": "T", "instructions": "Answer.", "citation": "C", "licence": "L",
  "scales": {"agree": {"type": "likert", "points": [{"value": 1, "label": "No"}, {"value": 2, "label": "Yes"}]}},
  "items": [{"id": "q1", "text": "Q1?", "scale": "agree"}, {"id": "q2", "text": "Q2?", "scale": "agree"}],
  "scoring": {"method": "sum", "subscales": [{"id": "total", "label": "Total", "items": ["q1", "q2"], "reverse": ["q2"]}]}
}"#;

fn err(text: &str) -> String {
    Instrument::from_json(text, "tiny.json")
        .unwrap_err()
        .to_string()
}

#[test]
fn the_good_file_scores_with_its_reverse_key() {
    let inst = Instrument::from_json(GOOD, "tiny.json").unwrap();
    let a = [("q1", 2.0), ("q2", 2.0)].into_iter().collect();
    // q1 = 2, q2 reversed on 1..2: 1 + 2 - 2 = 1; total 3.
    assert_eq!(inst.score(&a).unwrap().get("total"), Some(3.0));
}

#[test]
fn missing_field_names_file_and_field() {
    let e = err(&GOOD.replace(r#""citation": "C", "#, ""));
    assert!(e.starts_with("tiny.json: "), "{e}");
    assert!(e.contains("missing field `citation`"), "{e}");
}

#[test]
fn bad_item_names_its_index() {
    let e = err(&GOOD.replace(
        r#"{"id": "q2", "text": "Q2?", "#,
        r#"{"id": "q2", "txt": "Q2?", "#,
    ));
    assert!(e.contains("tiny.json: field `items[1]`"), "{e}");
    assert!(e.contains("unknown field `txt`"), "{e}");
}

#[test]
fn unknown_scale_name_is_invalid_with_path() {
    let e = err(&GOOD.replace(
        r#""text": "Q2?", "scale": "agree""#,
        r#""text": "Q2?", "scale": "agre""#,
    ));
    assert!(
        e.contains("tiny.json: field `items[1].scale`: no scale named `agre`"),
        "{e}"
    );
}

#[test]
fn scoring_key_with_unknown_item_is_invalid() {
    let e = err(&GOOD.replace(r#""items": ["q1", "q2"]"#, r#""items": ["q1", "q3"]"#));
    assert!(
        e.contains("field `scoring.subscales[0].items`: `q3` is not an item"),
        "{e}"
    );
}

#[test]
fn reverse_outside_subscale_and_bad_scale_are_invalid() {
    let e = err(&GOOD.replace(
        r#""items": ["q1", "q2"], "reverse""#,
        r#""items": ["q1"], "reverse""#,
    ));
    assert!(e.contains("field `scoring.subscales[0].reverse`"), "{e}");
    let e = err(&GOOD.replace(
        r#"{"value": 2, "label": "Yes"}"#,
        r#"{"value": 1, "label": "Yes"}"#,
    ));
    assert!(
        e.contains("field `scales.agree.points`: point values must be strictly increasing"),
        "{e}"
    );
    let e = err(&GOOD.replace(r#""method": "sum""#, r#""method": "summ""#));
    assert!(e.contains("field `scoring`: unknown variant `summ`"), "{e}");
}

#[test]
fn not_json_and_missing_file() {
    assert!(
        err("{").starts_with("tiny.json: EOF while parsing"),
        "{}",
        err("{")
    );
    let e = Instrument::load("/nonexistent/q.json").unwrap_err();
    assert!(matches!(e, QuestionnaireError::Read { .. }));
    assert!(e.to_string().contains("/nonexistent/q.json"));
}

/// The shipped TLX file with one change, for the scoring-key checks.
fn tlx_with(from: &str, to: &str) -> String {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../study_protocols/questionnaires/nasa_tlx.json"
    );
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.contains(from), "test edit `{from}` not found");
    text.replacen(from, to, 1)
}

#[test]
fn tlx_pairs_must_cover_all_fifteen_combinations() {
    // Make pair_mental_physical ask mental vs temporal: that pair is then asked twice.
    let text = tlx_with(
        r#""id": "physical",
            "label": "Physical Demand""#,
        r#""id": "temporal",
            "label": "Temporal Demand""#,
    );
    let e = Instrument::from_json(&text, "nasa_tlx.json")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(
            "field `scoring.pairs`: `pair_mental_temporal` repeats the pair mental / temporal"
        ),
        "{e}"
    );
    let text = tlx_with(
        r#",
      "pair_effort_frustration""#,
        "",
    );
    let e = Instrument::from_json(&text, "nasa_tlx.json")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("the 6 ratings make 15 pairs, 14 are listed"),
        "{e}"
    );
}

#[test]
fn a_broken_file_in_a_folder_is_named_by_its_path() {
    let dir =
        std::env::temp_dir().join(format!("tamer-questionnaires-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("a.json"), GOOD).unwrap();
    std::fs::write(dir.join("b.json"), GOOD).unwrap();
    let e = Instrument::load_dir(&dir).unwrap_err().to_string();
    assert!(
        e.contains("instrument id `tiny` is declared by both"),
        "{e}"
    );
    std::fs::write(dir.join("b.json"), GOOD.replace(r#""title": "T", "#, "")).unwrap();
    let e = Instrument::load_dir(&dir).unwrap_err().to_string();
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(e.contains("b.json: missing field `title`"), "{e}");
}
