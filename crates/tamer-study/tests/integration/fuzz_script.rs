//! Fuzzing the headless script loader ([`Script::from_json`], [`Script::load`]) with proptest,
//! as ordinary tests.
//!
//! Scripts are written by hand to replay sessions and drive CI, and a script that fails,
//! hangs or silently does nothing hours into a run wastes the run. Whatever the text,
//! loading must return (no panic, no hang) and either give a script or an error of the
//! loader's own kinds that names the script file. The inputs are the shipped scripts
//! (`study_protocols/scripts/*.json`, each checked against its protocol) with up to six
//! random edits of their JSON tree (see `common/mutate.rs`: values of the wrong type, times
//! at their edges, WAV paths to missing and non-WAV files, forms and blocks the protocol
//! does not have) and then of their text.
//!
//! Each property runs 1024 cases by default (`PROPTEST_CASES` overrides, e.g. for a longer
//! fuzzing run); each finishes in a few seconds in a release build.

use crate::common;

use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use common::mutate::{apply, apply_text, edit, text_edit};
use common::{bounded, config};
use proptest::prelude::*;
use tamer_study::headless::ExperimenterName;
use tamer_study::{Protocol, Script, ScriptError};

fn protocols_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../study_protocols")
}

/// The shipped scripts with their protocols: (script file, its text, the protocol).
fn shipped() -> &'static [(PathBuf, String, Arc<Protocol>)] {
    static FILES: OnceLock<Vec<(PathBuf, String, Arc<Protocol>)>> = OnceLock::new();
    FILES.get_or_init(|| {
        [
            ("demo.json", "demo_headless.json"),
            ("mountain_car.json", "mountain_car_headless.json"),
        ]
        .into_iter()
        .map(|(protocol, script)| {
            let path = protocols_dir().join("scripts").join(script);
            let text = std::fs::read_to_string(&path).unwrap();
            let protocol = Protocol::load(protocols_dir().join(protocol)).unwrap();
            (path, text, Arc::new(protocol))
        })
        .collect()
    })
}

/// A script file in the shipped scripts' folder, so their relative WAV paths resolve.
fn fuzzed_source() -> PathBuf {
    protocols_dir().join("scripts/fuzzed script.json")
}

/// What every load must satisfy: an error of the loader's own kinds whose message (with its
/// causes) names the script file; a script that loads says whether it needs speech.
fn check_load(source: &Path, result: &Result<Script, ScriptError>) -> Result<(), TestCaseError> {
    match result {
        Ok(script) => {
            prop_assert_eq!(&script.source, source);
            let _ = script.needs_speech();
        }
        Err(e) => {
            prop_assert!(
                matches!(
                    e,
                    ScriptError::Io { .. }
                        | ScriptError::Parse { .. }
                        | ScriptError::Invalid { .. }
                        | ScriptError::Wav { .. }
                        | ScriptError::MissingAnswers { .. }
                        | ScriptError::AnswersRejected { .. }
                ),
                "an error of another kind: {:?}",
                e
            );
            let text = tamer_study::error_text(e);
            let name = source.display().to_string();
            prop_assert!(
                text.contains(&name),
                "the error does not name the file: {}",
                text
            );
        }
    }
    Ok(())
}

#[test]
fn the_shipped_scripts_load() {
    for (path, text, protocol) in shipped() {
        let result = Script::from_json(text, &fuzzed_source(), protocol);
        assert!(result.is_ok(), "{}: {:?}", path.display(), result.err());
    }
}

proptest! {
    #![proptest_config(config(1024))]

    /// A shipped script with up to six random edits of its tree, then maybe of its text:
    /// a script or an error naming the file. Text that is not UTF-8 is read from a file,
    /// through `Script::load`.
    #[test]
    fn an_edited_script_loads_or_is_refused_naming_the_file(
        which in any::<prop::sample::Index>(),
        edits in proptest::collection::vec(edit(), 1..6),
        text in text_edit(),
    ) {
        let (_, original, protocol) = &shipped()[which.index(shipped().len())];
        let mut value: serde_json::Value = serde_json::from_str(original).unwrap();
        apply(&mut value, &edits);
        let bytes = apply_text(&serde_json::to_string_pretty(&value).unwrap(), &text);
        let protocol = Arc::clone(protocol);
        match String::from_utf8(bytes) {
            Ok(text) => {
                let source = fuzzed_source();
                let s = source.clone();
                let result = bounded(move || Script::from_json(&text, &s, &protocol));
                check_load(&source, &result)?;
            }
            Err(e) => {
                let dir = tempfile::tempdir().unwrap();
                let source = dir.path().join("fuzzed script.json");
                std::fs::write(&source, e.as_bytes()).unwrap();
                let s = source.clone();
                let result = bounded(move || Script::load(&s, &protocol));
                prop_assert!(matches!(result, Err(ScriptError::Io { .. })), "{:?}", result.as_ref().err());
                check_load(&source, &result)?;
            }
        }
    }

    /// A timed event of any kind put into any block of a shipped script at any time: loaded
    /// only when the event can happen (a known block and key, a time in order and within
    /// the block and `repeat_every`), and otherwise refused naming the file.
    #[test]
    fn an_event_at_any_time_in_any_block_loads_or_is_refused(
        which in any::<prop::sample::Index>(),
        block in proptest::sample::select(&["practice", "default", "nlp", "deep-tamer", "nlp-pauses", "deep-tamer-pauses", "reach", ""][..]),
        at in prop_oneof![Just(-1.0), Just(0.0), Just(1e-9), Just(89.999), Just(90.0), Just(1e300), 0.0..600.0f64],
        event in prop_oneof![
            Just(serde_json::json!({"key": "ArrowUp"})),
            Just(serde_json::json!({"key": "Space"})),
            Just(serde_json::json!({"experimenter": "pause"})),
            Just(serde_json::json!({"experimenter": "skip"})),
            Just(serde_json::json!({"wav": "../../assets/audio/good_job.wav"})),
            Just(serde_json::json!({"wav": "../../assets/audio/missing.wav"})),
            Just(serde_json::json!({"key": "ArrowUp", "experimenter": "resume"})),
        ],
        repeat_every in prop::option::of(prop_oneof![Just(0.0), Just(5.0), 0.0..100.0f64]),
    ) {
        let (_, original, protocol) = &shipped()[which.index(shipped().len())];
        let mut value: serde_json::Value = serde_json::from_str(original).unwrap();
        let mut event = event.clone();
        event["at"] = at.into();
        let slot = &mut value["blocks"][block];
        if !slot.is_object() {
            *slot = serde_json::json!({});
        }
        match &mut slot["events"] {
            serde_json::Value::Array(events) => events.push(event),
            other => *other = serde_json::json!([event]),
        }
        if let Some(r) = repeat_every {
            slot["repeat_every"] = r.into();
        }
        let text = value.to_string();
        let protocol = Arc::clone(protocol);
        let source = fuzzed_source();
        let s = source.clone();
        let p = Arc::clone(&protocol);
        let result = bounded(move || Script::from_json(&text, &s, &p));
        check_load(&source, &result)?;
        if let Ok(script) = &result {
            let b = &script.blocks[block];
            let last = b.events.last().unwrap();
            prop_assert!(last.at.is_finite() && last.at >= 0.0);
            prop_assert!(b.events.windows(2).all(|w| w[0].at <= w[1].at), "out of order");
            if let Some(r) = b.repeat_every {
                prop_assert!(r > 0.0 && last.at < r);
            }
            if let Some(key) = &last.key {
                prop_assert!(protocol.keys.contains_key(key));
            }
            let pause = b.events.iter().any(|e| e.experimenter == Some(ExperimenterName::Pause));
            if let (Some(m), false, false) = (protocol.training.minutes, block == "practice", pause) {
                prop_assert!(last.at < m * 60.0, "{} s is past the block's end", last.at);
            }
        }
    }
}
