//! Headless scripts are checked against their protocol before a session starts; errors name
//! the script file and the field.
use std::path::{Path, PathBuf};
use tamer_study::{Protocol, Script, ScriptError};

fn protocols_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../study_protocols")
}

fn check(script: serde_json::Value) -> Result<Script, ScriptError> {
    let protocol = Protocol::load(protocols_dir().join("mountain_car.json")).unwrap();
    let source = protocols_dir().join("scripts/test.json");
    Script::from_json(&script.to_string(), &source, &protocol)
}

fn message(script: serde_json::Value) -> String {
    check(script).unwrap_err().to_string()
}

#[test]
fn the_shipped_scripts_load_with_their_recordings() {
    for (protocol, script) in [
        ("demo.json", "demo_headless.json"),
        ("mountain_car.json", "mountain_car_headless.json"),
    ] {
        let p = Protocol::load(protocols_dir().join(protocol)).unwrap();
        let s = Script::load(protocols_dir().join("scripts").join(script), &p).unwrap();
        assert!(s.needs_speech(), "{script}");
    }
}

#[test]
fn bad_scripts_name_the_field() {
    let err =
        message(serde_json::json!({"blocks": {"nlp": {"events": [{"at": 1, "key": "Space"}]}}}));
    assert!(
        err.contains("test.json") && err.contains("blocks.nlp.events[0].key"),
        "{err}"
    );
    assert!(
        err.contains("ArrowUp"),
        "the protocol's keys are listed: {err}"
    );
    let err = message(serde_json::json!({"blocks": {"nlp-pause": {}}}));
    assert!(
        err.contains("blocks.nlp-pause") && err.contains("nlp-pauses"),
        "{err}"
    );
    let err = message(serde_json::json!({"blocks": {"nlp": {"events": [{"at": 1}]}}}));
    assert!(
        err.contains("exactly one of `key`, `wav` and `experimenter`"),
        "{err}"
    );
    let err = message(serde_json::json!({"blocks": {"default": {"teacher": {"person": "guru"}}}}));
    assert!(
        err.contains("blocks.default.teacher.person") && err.contains("novice"),
        "{err}"
    );
    let err = message(serde_json::json!({"answers_after": {"keys": {}}}));
    assert!(err.contains("answers_after.keys"), "{err}");
    let err = message(serde_json::json!({"scoring": 0.1}));
    assert!(
        err.contains("scoring_seconds"),
        "unknown fields list the known ones: {err}"
    );
    let err = message(serde_json::json!({"blocks": {"default": {"events": [
        {"at": 1, "experimenter": "halt"}]}}}));
    assert!(
        err.contains("blocks.default.events[0].experimenter") && err.contains("pause"),
        "{err}"
    );
}
