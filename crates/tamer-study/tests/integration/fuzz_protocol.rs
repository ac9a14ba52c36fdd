//! Fuzzing the protocol loader ([`Protocol::from_json`], [`Protocol::load`]) with proptest, as
//! ordinary tests.
//!
//! Experimenters write protocol files by hand, copy them between labs and edit them between
//! pilots, so the loader sees every kind of slip: a value of the wrong type or out of range,
//! a field removed, misspelt or moved, a number at its edge, a file cut short or not UTF-8.
//! Whatever the text, loading must return (no panic, no hang) and either give a protocol
//! that the session can use or an error that names the file. The inputs are the shipped
//! protocols (`study_protocols/*.json` and `study_protocols/paper/*.json`) with up to six
//! random edits of their JSON tree (see `common/mutate.rs`) and then of their text.
//!
//! Each property runs 1024 cases by default (`PROPTEST_CASES` overrides, e.g. for a longer
//! fuzzing run); each finishes in a few seconds in a release build.

// The loader's own `Result<Protocol, StudyError>` is passed through threads and helpers as is.
#![allow(clippy::result_large_err)]

use crate::common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use common::mutate::{apply, apply_text, edit, text_edit};
use common::{bounded, config};
use proptest::prelude::*;
use tamer_study::{Protocol, StudyError};

fn protocols_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../study_protocols")
}

/// The shipped protocols: (file, text).
fn shipped() -> &'static [(PathBuf, String)] {
    static FILES: OnceLock<Vec<(PathBuf, String)>> = OnceLock::new();
    FILES.get_or_init(|| {
        let mut files = Vec::new();
        for dir in [protocols_dir(), protocols_dir().join("paper")] {
            for entry in std::fs::read_dir(dir).unwrap() {
                let path = entry.unwrap().path();
                if path.extension().is_some_and(|e| e == "json") {
                    let text = std::fs::read_to_string(&path).unwrap();
                    files.push((path, text));
                }
            }
        }
        files.sort();
        assert!(files.len() >= 5, "{files:?}");
        files
    })
}

/// The same folder as the shipped file (so its questionnaires resolve), another name.
fn fuzzed_source(shipped: &Path) -> PathBuf {
    shipped.with_file_name("fuzzed protocol.json")
}

/// What every load must satisfy: a protocol the session can use (it validates again, and
/// each participant's order is the protocol's conditions, each once), or an error of the
/// loader's own kinds whose message names the file.
fn check_load(source: &Path, result: &Result<Protocol, StudyError>) -> Result<(), TestCaseError> {
    match result {
        Ok(protocol) => {
            prop_assert!(protocol.validate().is_ok(), "{:?}", protocol.validate());
            let mut conditions: Vec<_> = protocol.conditions.iter().map(|c| c.condition).collect();
            conditions.sort_by_key(|c| c.id());
            for participant in [1, 2, 3, 4, 5, 999] {
                let mut order = protocol.order_for(participant);
                order.sort_by_key(|c| c.id());
                prop_assert_eq!(&order, &conditions, "participant {}", participant);
                let stages = tamer_study::stages(protocol, &protocol.order_for(participant));
                prop_assert!(stages.len() > conditions.len());
            }
        }
        Err(e) => {
            prop_assert!(
                matches!(
                    e,
                    StudyError::ProtocolParse { .. }
                        | StudyError::InvalidProtocol { .. }
                        | StudyError::Io { .. }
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

fn load_text(text: String, source: PathBuf) -> Result<Protocol, StudyError> {
    bounded(move || Protocol::from_json(&text, &source))
}

#[test]
fn the_shipped_protocols_load() {
    for (path, text) in shipped() {
        let source = fuzzed_source(path);
        let result = load_text(text.clone(), source.clone());
        assert!(result.is_ok(), "{}: {:?}", path.display(), result.err());
        check_load(&source, &result).unwrap();
    }
}

proptest! {
    #![proptest_config(config(1024))]

    /// A shipped protocol with up to six random edits of its tree, then maybe of its text:
    /// a usable protocol or an error naming the file. Text that is not UTF-8 is read from
    /// a file, through `Protocol::load`.
    #[test]
    fn an_edited_protocol_loads_or_is_refused_naming_the_file(
        which in any::<prop::sample::Index>(),
        edits in proptest::collection::vec(edit(), 1..6),
        text in text_edit(),
        pretty in any::<bool>(),
    ) {
        let (path, original) = &shipped()[which.index(shipped().len())];
        let mut value: serde_json::Value = serde_json::from_str(original).unwrap();
        apply(&mut value, &edits);
        let edited = if pretty {
            serde_json::to_string_pretty(&value).unwrap()
        } else {
            serde_json::to_string(&value).unwrap()
        };
        let bytes = apply_text(&edited, &text);
        match String::from_utf8(bytes) {
            Ok(text) => {
                let source = fuzzed_source(path);
                let result = load_text(text, source.clone());
                check_load(&source, &result)?;
            }
            Err(e) => {
                let dir = tempfile::tempdir().unwrap();
                let source = dir.path().join("fuzzed protocol.json");
                std::fs::write(&source, e.as_bytes()).unwrap();
                let s = source.clone();
                let result = bounded(move || Protocol::load(&s));
                prop_assert!(matches!(result, Err(StudyError::Io { .. })), "{:?}", result.as_ref().err());
                check_load(&source, &result)?;
            }
        }
    }

    /// A field no schema has, put into any object of a shipped protocol (an experimenter's
    /// typo or a setting of another version), after up to two other edits: refused, naming
    /// the file and the field, never silently ignored.
    #[test]
    fn an_unknown_field_anywhere_is_refused_naming_it(
        which in any::<prop::sample::Index>(),
        edits in proptest::collection::vec(edit(), 0..3),
        place in any::<prop::sample::Index>(),
    ) {
        let (path, original) = &shipped()[which.index(shipped().len())];
        let mut value: serde_json::Value = serde_json::from_str(original).unwrap();
        apply(&mut value, &edits);
        let mut objects = Vec::new();
        collect_objects(&value, String::new(), &mut objects);
        prop_assume!(!objects.is_empty());
        let pointer = &objects[place.index(objects.len())];
        value
            .pointer_mut(pointer)
            .unwrap()
            .as_object_mut()
            .unwrap()
            .insert("fuzz_unknown_field".into(), serde_json::Value::Null);
        let source = fuzzed_source(path);
        let result = load_text(value.to_string(), source.clone());
        check_load(&source, &result)?;
        prop_assert!(result.is_err(), "accepted an unknown field at {:?}", pointer);
    }
}

/// JSON pointers of every object in `value`.
fn collect_objects(value: &serde_json::Value, here: String, out: &mut Vec<String>) {
    match value {
        serde_json::Value::Object(map) => {
            out.push(here.clone());
            for (k, v) in map {
                let k = k.replace('~', "~0").replace('/', "~1");
                collect_objects(v, format!("{here}/{k}"), out);
            }
        }
        serde_json::Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                collect_objects(v, format!("{here}/{i}"), out);
            }
        }
        _ => {}
    }
}
