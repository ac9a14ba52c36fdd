//! Spoken advice through a whole study: a headless nlp-advice session with a simulated
//! expert who advises, its log, and the exported tables that carry the advice.
use std::path::Path;
use tamer_study::export::{Recordings, export};
use tamer_study::{Event, Protocol, Script, read_log, run_session};

fn protocol() -> Protocol {
    let text = serde_json::json!({
        "id": "advice", "title": "advice",
        "domain": {"env": "mountain-car", "params": {"max_episode_steps": 200}},
        "step_rate_hz": 10.0, "seed": 5,
        "conditions": [{"condition": "nlp-advice"}],
        "order": {"policy": "fixed"},
        "practice": {"iterations": 2, "unit": "episodes", "condition": "deep-tamer"},
        "training": {"episodes": 6},
        "evaluation": {"runs": 3},
        "pauses": {"key_pause_seconds": 2.0},
        "keys": {"ArrowUp": 1.0, "ArrowDown": -1.0},
        "microphone": "voice-activity",
        "questionnaires": {"pre": [], "post_condition": []}
    });
    let origin = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../study_protocols/advice.json");
    Protocol::from_json(&text.to_string(), &origin).unwrap()
}

/// Rows of a CSV file as maps from the header's names.
fn rows(path: &Path) -> Vec<std::collections::BTreeMap<String, String>> {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header = reader.headers().unwrap().clone();
    reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            header
                .iter()
                .map(str::to_owned)
                .zip(r.iter().map(str::to_owned))
                .collect()
        })
        .collect()
}

#[test]
fn advice_is_logged_and_exported_with_its_action_and_the_oracles_verdict_on_it() {
    let dir = tempfile::tempdir().unwrap();
    let p = protocol();
    let script = serde_json::json!({
        "scoring_seconds": 0.3,
        "blocks": {"default": {"teacher": {"person": "expert", "scorer": "bank"}}}
    });
    let script = Script::from_json(&script.to_string(), &dir.path().join("s.json"), &p).unwrap();
    let log = run_session(p, dir.path(), "P01", &script).unwrap();
    let records = read_log(&log).unwrap().records;
    let advice: Vec<&str> = (records.iter())
        .filter_map(|r| match &r.event {
            Event::Advice {
                condition: Some(_),
                action_name,
                ..
            } => Some(action_name.as_str()),
            _ => None,
        })
        .collect();
    // Six episodes with an expert who advises on half of its phrases: of the 20 or so it
    // says, five or fewer are advice with a chance of about 2%.
    let said = (records.iter())
        .filter(|r| matches!(r.event, Event::UtteranceScored { .. }))
        .count();
    assert!(
        advice.len() >= 6 && 2 * advice.len() >= said / 2,
        "{} of {said}",
        advice.len()
    );
    for name in &advice {
        assert!(
            ["push_left", "no_push", "push_right"].contains(name),
            "{name}"
        );
    }
    let out = dir.path().join("export");
    export(dir.path(), &out, Recordings::Include).unwrap();
    let feedback = rows(&out.join("feedback.csv"));
    let advised: Vec<_> = feedback
        .iter()
        .filter(|r| !r["advice"].is_empty())
        .collect();
    assert_eq!(advised.len(), advice.len());
    for row in &advised {
        // Advice has no value of its own; the oracle judged the advised action.
        assert_eq!(row["value"], "");
        assert_eq!(row["source"], "speech");
        let verdict: f64 = row["oracle_value"].parse().unwrap();
        assert!((-2.0..=2.0).contains(&verdict));
    }
    // The expert's advice is the oracle's best action 95% of the time: mostly +2.
    let mean: f64 = advised
        .iter()
        .map(|r| r["oracle_value"].parse::<f64>().unwrap())
        .sum::<f64>()
        / advised.len() as f64;
    assert!(mean > 1.0, "{mean}");
    let conditions = rows(&out.join("conditions.csv"));
    assert_eq!(conditions.len(), 1);
    assert_eq!(conditions[0]["advice_events"], advice.len().to_string());
}
