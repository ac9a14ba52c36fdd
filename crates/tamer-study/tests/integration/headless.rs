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

#[test]
fn a_pause_that_is_never_resumed_is_refused_at_load() {
    let block = |events: serde_json::Value, repeat: Option<f64>| {
        let mut b = serde_json::json!({ "events": events });
        if let Some(r) = repeat {
            b["repeat_every"] = r.into();
        }
        shipped_with(serde_json::json!({"nlp": b}))
    };
    let pause = |at: f64| serde_json::json!({"at": at, "experimenter": "pause"});
    let resume = |at: f64| serde_json::json!({"at": at, "experimenter": "resume"});
    let err = message(block(serde_json::json!([resume(1.0), pause(9.0)]), None));
    assert!(
        err.contains("test.json")
            && err.contains("blocks.nlp.events[1].experimenter")
            && err.contains("later `resume`"),
        "{err}"
    );
    // Events come in time order; one written out of order is refused, not reordered.
    let err = message(block(serde_json::json!([resume(12.0), pause(9.0)]), None));
    assert!(
        err.contains("blocks.nlp.events[1].at") && err.contains("time order"),
        "{err}"
    );
    // Repeating brings the resume round again.
    check(block(
        serde_json::json!([resume(1.0), pause(9.0)]),
        Some(12.0),
    ))
    .unwrap();
    let err = message(block(serde_json::json!([pause(9.0)]), Some(12.0)));
    assert!(err.contains("blocks.nlp.events[0].experimenter"), "{err}");
    check(block(
        serde_json::json!([pause(2.0), {"at": 3.0, "experimenter": "skip"}]),
        None,
    ))
    .unwrap();
    let err = message(block(
        serde_json::json!([{"at": -1.0, "key": "ArrowUp"}]),
        None,
    ));
    assert!(
        err.contains("blocks.nlp.events[0].at") && err.contains(">= 0"),
        "{err}"
    );
}

/// The shipped mountain-car script (complete answers for every form) with `blocks`.
fn shipped_with(blocks: serde_json::Value) -> serde_json::Value {
    let text = std::fs::read_to_string(protocols_dir().join("scripts/mountain_car_headless.json"))
        .unwrap();
    let mut script: serde_json::Value = serde_json::from_str(&text).unwrap();
    script["blocks"] = blocks;
    script
}

#[test]
fn answers_are_checked_against_the_forms_at_load() {
    let base = shipped_with(serde_json::json!({}));
    check(base.clone()).unwrap();
    let mut missing = base.clone();
    missing["answers"].as_object_mut().unwrap().remove("nars");
    let err = message(missing);
    assert!(
        err.contains("test.json") && err.contains("field `answers.nars`"),
        "{err}"
    );
    let mut out_of_range = base.clone();
    out_of_range["answers"]["nars"]["nars3"] = 9.into();
    let err = message(out_of_range);
    assert!(
        err.contains("field `answers.nars`") && err.contains("nars3"),
        "{err}"
    );
    let mut after = base.clone();
    after["answers_after"]["nlp"]["sus"] = serde_json::json!({"sus1": 0});
    let err = message(after);
    assert!(
        err.contains("field `answers.sus`") && err.contains("after nlp") && err.contains("sus1"),
        "{err}"
    );
    let mut unknown = base.clone();
    unknown["answers"]["panas"] = serde_json::json!({});
    let err = message(unknown);
    assert!(
        err.contains("field `answers.panas`") && err.contains("nasa_tlx"),
        "{err}"
    );
    let mut unknown = base.clone();
    unknown["answers_after"]["nlp"]["nars"] = serde_json::json!({});
    let err = message(unknown);
    assert!(err.contains("field `answers_after.nlp.nars`"), "{err}");
    // Declining consent reaches no form.
    check(serde_json::json!({"consent": false})).unwrap();
}

#[test]
fn events_that_could_never_happen_are_refused_at_load() {
    let key = |at: f64| serde_json::json!({"at": at, "key": "ArrowUp"});
    // Past the period that replays them.
    let err = message(shipped_with(serde_json::json!({
        "nlp": {"events": [key(1.0), key(13.0)], "repeat_every": 12.0}
    })));
    assert!(
        err.contains("blocks.nlp.events[1].at") && err.contains("repeat_every"),
        "{err}"
    );
    // Past the end of a block bounded by minutes (the shipped protocol's budget, here 90 s).
    let protocol = Protocol::load(protocols_dir().join("demo.json")).unwrap();
    let minutes = protocol.training.minutes.unwrap();
    let source = protocols_dir().join("scripts/test.json");
    let script = |at: f64| {
        let text =
            std::fs::read_to_string(protocols_dir().join("scripts/demo_headless.json")).unwrap();
        let mut script: serde_json::Value = serde_json::from_str(&text).unwrap();
        script["blocks"] = serde_json::json!({"deep-tamer": {"events": [key(at)]}});
        Script::from_json(&script.to_string(), &source, &protocol)
    };
    let err = script(minutes * 60.0 + 1.0).unwrap_err().to_string();
    assert!(
        err.contains("blocks.deep-tamer.events[0].at") && err.contains("never happens"),
        "{err}"
    );
    script(minutes * 60.0 - 1.0).unwrap();
}
