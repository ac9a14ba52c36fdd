//! Bad input to `tamer-lab study`: a clear message naming the file and field, a non-zero
//! exit, and whatever was already written left intact.
use crate::study_common;
use std::path::Path;
use study_common::*;

fn fails(args: &[&str]) -> String {
    let out = tamer_lab(args);
    assert!(
        !out.status.success(),
        "tamer-lab {} succeeded",
        args.join(" ")
    );
    String::from_utf8(out.stderr).unwrap()
}

fn write(dir: &Path, name: &str, value: &serde_json::Value) -> String {
    let path = dir.join(name);
    std::fs::write(&path, value.to_string()).unwrap();
    path.to_str().unwrap().to_owned()
}

#[test]
fn broken_protocols_name_the_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let good = short_protocol(dir.path(), 50, serde_json::json!({"episodes": 1}), 1, &[]);
    let text = std::fs::read_to_string(&good).unwrap();
    let unknown = dir.path().join("unknown.json");
    std::fs::write(
        &unknown,
        text.replacen("\"nlp-pauses\"", "\"nlp-pause\"", 1),
    )
    .unwrap();
    let err = fails(&["study", "plan", "--protocol", unknown.to_str().unwrap()]);
    assert!(
        err.contains("unknown.json") && err.contains("conditions[3].condition"),
        "{err}"
    );
    assert!(
        err.contains("nlp-pauses"),
        "the allowed names are listed: {err}"
    );
    let torn = dir.path().join("torn.json");
    std::fs::write(&torn, &text[..text.len() / 2]).unwrap();
    let err = fails(&["study", "plan", "--protocol", torn.to_str().unwrap()]);
    assert!(err.contains("torn.json") && err.contains("field"), "{err}");
}

#[test]
fn a_broken_questionnaire_file_refuses_the_session_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let forms = dir.path().join("forms");
    std::fs::create_dir(&forms).unwrap();
    let sus = std::fs::read_to_string(format!("{ROOT}/study_protocols/questionnaires/sus.json"))
        .unwrap()
        .replacen("\"items\"", "\"itemz\"", 1);
    std::fs::write(forms.join("sus.json"), sus).unwrap();
    let protocol = short_protocol(dir.path(), 50, serde_json::json!({"episodes": 1}), 1, &[]);
    let mut p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&protocol).unwrap()).unwrap();
    p["questionnaires"]["dir"] = forms.to_str().unwrap().into();
    let protocol = write(dir.path(), "p.json", &p);
    let script = write(dir.path(), "s.json", &serde_json::json!({}));
    let data = dir.path().join("data");
    let err = fails(&headless_args(
        "run",
        &protocol,
        data.to_str().unwrap(),
        &script,
        "P01",
    ));
    assert!(err.contains("sus.json") && err.contains("itemz"), "{err}");
    assert!(
        !data.join("short/P01").exists(),
        "the participant id was used up"
    );
}

#[test]
fn a_missing_wav_and_an_unwritable_data_dir_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let protocol = short_protocol(dir.path(), 50, serde_json::json!({"episodes": 1}), 1, &[]);
    let protocol = protocol.to_str().unwrap();
    let script = write(
        dir.path(),
        "s.json",
        &serde_json::json!({"answers": {"sus": sus(3)}, "blocks": {"nlp": {"events": [
            {"at": 1.0, "wav": clip("good_job.wav")},
            {"at": 2.0, "wav": "no_such_clip.wav"}
        ]}}}),
    );
    let data = dir.path().join("data");
    let err = fails(&headless_args(
        "run",
        protocol,
        data.to_str().unwrap(),
        &script,
        "P01",
    ));
    assert!(
        err.contains("s.json") && err.contains("blocks.nlp.events[1].wav"),
        "{err}"
    );
    assert!(err.contains("no_such_clip.wav"), "{err}");
    assert!(!data.exists());

    // A data directory under a plain file cannot be created.
    let ok_script = write(
        dir.path(),
        "ok.json",
        &serde_json::json!({"answers": {"sus": sus(3)}}),
    );
    let file = dir.path().join("plain-file");
    std::fs::write(&file, "not a folder").unwrap();
    let bad_data = file.join("data");
    let err = fails(&headless_args(
        "run",
        protocol,
        bad_data.to_str().unwrap(),
        &ok_script,
        "P01",
    ));
    assert!(err.contains(bad_data.to_str().unwrap()), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "not a folder");
}

#[test]
fn a_script_without_answers_is_refused_at_load_and_a_cut_off_log_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let protocol = short_protocol(dir.path(), 50, serde_json::json!({"episodes": 1}), 1, &[]);
    let protocol = protocol.to_str().unwrap();
    let data = dir.path().join("data");
    let data = data.to_str().unwrap();
    // No SUS answers: refused before the session starts, so the id stays free.
    let stops = write(dir.path(), "stops.json", &serde_json::json!({}));
    let err = fails(&headless_args("run", protocol, data, &stops, "P01"));
    assert!(
        err.contains("stops.json") && err.contains("answers.sus") && err.contains("after"),
        "{err}"
    );
    let log = Path::new(data).join("short/P01/session.jsonl");
    assert!(!log.exists());
    let full = write(
        dir.path(),
        "full.json",
        &serde_json::json!({"answers": {"sus": sus(3)}}),
    );
    tamer_lab_ok(&headless_args("run", protocol, data, &full, "P01"));
    // Cut the log where a session killed at the first form leaves it.
    let text = std::fs::read_to_string(&log).unwrap();
    let at = text
        .find("\"name\":\"questionnaire sus after deep-tamer\"")
        .unwrap();
    let end = at + text[at..].find('\n').unwrap() + 1;
    std::fs::write(&log, &text[..end]).unwrap();
    let written = std::fs::read(&log).unwrap();
    let lines = log_lines(&log);
    assert_eq!(lines.last().unwrap()["event"], "stage_started");
    // The id is taken, and refusing it changes nothing.
    let err = fails(&headless_args("run", protocol, data, &full, "P01"));
    assert!(err.contains("P01") && err.contains("resume"), "{err}");
    assert_eq!(std::fs::read(&log).unwrap(), written);
    // Resuming with a complete script finishes the session after what was written.
    tamer_lab_ok(&headless_args("resume", protocol, data, &full, "P01"));
    let after = std::fs::read(&log).unwrap();
    assert_eq!(&after[..written.len()], &written[..]);
    let lines = log_lines(&log);
    assert_eq!(events(&lines, "session_resumed").len(), 1);
    assert_eq!(events(&lines, "questionnaire").len(), 4);
    assert_eq!(lines.last().unwrap()["event"], "session_finished");
}

#[test]
fn an_aborted_session_exits_non_zero_and_keeps_its_log() {
    let dir = tempfile::tempdir().unwrap();
    let protocol = short_protocol(dir.path(), 50, serde_json::json!({"episodes": 2}), 1, &[]);
    let protocol = protocol.to_str().unwrap();
    let data = dir.path().join("data");
    let data = data.to_str().unwrap();
    let script = write(
        dir.path(),
        "aborts.json",
        &serde_json::json!({
            "answers": {"sus": sus(3)},
            "blocks": {"default": {"events": [{"at": 1.0, "experimenter": "abort"}]}}
        }),
    );
    let err = fails(&headless_args("run", protocol, data, &script, "P01"));
    let log = Path::new(data).join("short/P01/session.jsonl");
    assert!(
        err.contains("aborted") && err.contains(log.to_str().unwrap()),
        "{err}"
    );
    let lines = log_lines(&log);
    assert_eq!(lines.last().unwrap()["event"], "session_aborted");
    assert_eq!(events(&lines, "session_finished").len(), 0);
}
