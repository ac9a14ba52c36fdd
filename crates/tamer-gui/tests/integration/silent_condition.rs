//! The end screen's flag for a spoken condition that heard nothing, read from the log as
//! the worker reads it at the session's end: a headless session whose nlp block got no
//! speech is flagged, one whose simulated teacher spoke is not, and key conditions never
//! are; and through the window, the end screen shows it.
use std::path::Path;
use tamer_learner::Condition;
use tamer_study::{Protocol, Script, read_log, run_session};

use crate::common;

use common::{advance, click, harness, shows};

/// Two short conditions, keys and evaluative speech, without practice or forms.
fn protocol_json() -> serde_json::Value {
    serde_json::json!({
        "id": "silent", "title": "silent",
        "domain": {"env": "mountain-car", "params": {"max_episode_steps": 100}},
        "step_rate_hz": 10.0, "seed": 5,
        "conditions": [{"condition": "deep-tamer"}, {"condition": "nlp"}],
        "order": {"policy": "fixed"},
        "practice": {"iterations": 0, "unit": "episodes", "condition": "deep-tamer"},
        "training": {"episodes": 2},
        "evaluation": {"runs": 1},
        "pauses": {"key_pause_seconds": 2.0},
        "keys": {"ArrowUp": 1.0, "ArrowDown": -1.0},
        "microphone": "voice-activity",
        "questionnaires": {"pre": [], "post_condition": []}
    })
}

fn protocol() -> Protocol {
    let text = protocol_json();
    let origin = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../study_protocols/silent.json");
    Protocol::from_json(&text.to_string(), &origin).unwrap()
}

/// The spoken conditions the end screen flags after a session run from `script`.
fn flagged(script: serde_json::Value) -> Vec<Condition> {
    let dir = tempfile::tempdir().unwrap();
    let p = protocol();
    let script = Script::from_json(&script.to_string(), &dir.path().join("s.json"), &p).unwrap();
    let log = run_session(p, dir.path(), "P01", &script).unwrap();
    read_log(&log).unwrap().spoken_conditions_without_speech()
}

#[test]
fn a_spoken_condition_that_heard_nothing_is_flagged_and_one_that_heard_speech_is_not() {
    // Nobody speaks or presses a key: the nlp block heard nothing; deep-tamer is not spoken.
    assert_eq!(flagged(serde_json::json!({})), [Condition::Nlp]);
    // The simulated expert speaks in nlp (phrases rated by the bank) and presses keys in
    // deep-tamer.
    let teacher = serde_json::json!({"person": "expert", "scorer": "bank"});
    assert_eq!(
        flagged(serde_json::json!({"blocks": {"default": {"teacher": teacher}}})),
        []
    );
}

/// Through the window: the session runs to its end with nobody speaking, and the end
/// screen says it is not a clean finish.
#[test]
fn the_end_screen_says_a_spoken_condition_heard_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("silent.json");
    std::fs::write(&path, protocol_json().to_string()).unwrap();
    let (mut h, clock) = harness(&path, &dir.path().join("data"), false);
    click(&mut h, "Start session");
    for _ in 0..120 {
        if shows(&h, "Session ended") {
            break;
        }
        for label in ["I agree: continue", "Continue", "Finish"] {
            if shows(&h, label) {
                click(&mut h, label);
            }
        }
        advance(&mut h, &clock, 1.0);
    }
    assert!(shows(&h, "Session ended"), "the session did not end");
    assert!(shows(&h, "not a clean finish"));
    assert!(shows(
        &h,
        "The spoken condition(s) nlp trained without one utterance"
    ));
}
