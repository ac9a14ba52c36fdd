//! Faults that used to lose or corrupt study data: two writers on one log, a log whose
//! last record lacks its newline, participant ids that share a number, and the like.
use crate::study_common;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use study_common::*;

/// A headless session of 4 conditions x `episodes` 100-step episodes taught by a simulated
/// expert, written into `dir`: the protocol's and script's paths.
fn keys_session(dir: &std::path::Path, episodes: u32) -> (String, String) {
    let protocol = short_protocol(
        dir,
        100,
        serde_json::json!({ "episodes": episodes }),
        2,
        &[],
    );
    let script = serde_json::json!({
        "answers": {"sus": sus(4)},
        "blocks": {"default": {"teacher": {"person": "expert", "seed": 9}}}
    });
    let script_path = dir.join("script.json");
    std::fs::write(&script_path, script.to_string()).unwrap();
    (
        protocol.to_str().unwrap().to_owned(),
        script_path.to_str().unwrap().to_owned(),
    )
}

#[test]
fn a_resume_beside_a_live_session_is_refused_naming_its_pid() {
    let dir = tempfile::tempdir().unwrap();
    let (protocol, script) = keys_session(dir.path(), 40);
    let data = dir.path().join("data");
    let data_dir = data.to_str().unwrap();
    let log_path = data.join("short/P03/session.jsonl");
    let mut live = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args(headless_args("run", &protocol, data_dir, &script, "P03"))
        .current_dir(ROOT)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !std::fs::read_to_string(&log_path)
        .unwrap_or_default()
        .contains("\"event\":\"env_step\"")
    {
        assert!(
            live.try_wait().unwrap().is_none(),
            "the session ended early"
        );
        assert!(started.elapsed() < Duration::from_secs(60), "no progress");
        std::thread::sleep(Duration::from_millis(5));
    }
    let out = tamer_lab(&headless_args(
        "resume", &protocol, data_dir, &script, "P03",
    ));
    let still_running = live.try_wait().unwrap().is_none();
    live.kill().unwrap();
    live.wait().unwrap();
    assert!(still_running, "the live session ended before the resume");
    assert!(!out.status.success(), "the second writer was let in");
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("short/P03/session.jsonl")
            && err.contains(&format!("in use by process {}", live.id())),
        "{err}"
    );
    // The killed session may have left a torn last line; count whole events only.
    let text = std::fs::read_to_string(&log_path).unwrap();
    assert_eq!(text.matches("\"event\":\"session_resumed\"").count(), 0);
    assert_eq!(text.matches("\"event\":\"session_started\"").count(), 1);
}

#[test]
fn export_leaves_out_a_damaged_log_with_a_warning_and_keeps_the_others() {
    let dir = tempfile::tempdir().unwrap();
    let protocol = short_protocol(dir.path(), 20, serde_json::json!({"episodes": 1}), 1, &[]);
    let protocol = protocol.to_str().unwrap();
    let script = dir.path().join("declines.json");
    std::fs::write(&script, r#"{"consent": false}"#).unwrap();
    let script = script.to_str().unwrap();
    let data = dir.path().join("data");
    let data_dir = data.to_str().unwrap();
    for who in ["P01", "P02"] {
        tamer_lab_ok(&headless_args("run", protocol, data_dir, script, who));
    }
    // Two records glued onto one line: a complete line that is not an event.
    let bad = data.join("short/P01/session.jsonl");
    let text = std::fs::read_to_string(&bad).unwrap();
    std::fs::write(&bad, text.replacen('\n', "", 1)).unwrap();
    let out_dir = dir.path().join("export");
    let out = tamer_lab(&[
        "study",
        "export",
        data_dir,
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("warning: left out ") && err.contains("short/P01/session.jsonl: line 1"),
        "{err}"
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.starts_with("1 session(s)"), "{stdout}");
    let sessions = std::fs::read_to_string(out_dir.join("sessions.csv")).unwrap();
    let participants: Vec<&str> = sessions
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(participants, ["P02"]);
}

#[test]
fn a_participant_id_with_a_used_number_is_refused_naming_both() {
    let dir = tempfile::tempdir().unwrap();
    let protocol = short_protocol(dir.path(), 20, serde_json::json!({"episodes": 1}), 1, &[]);
    let protocol = protocol.to_str().unwrap();
    let script = dir.path().join("declines.json");
    std::fs::write(&script, r#"{"consent": false}"#).unwrap();
    let script = script.to_str().unwrap();
    let data = dir.path().join("data");
    let data_dir = data.to_str().unwrap();
    tamer_lab_ok(&headless_args("run", protocol, data_dir, script, "P01"));
    for id in ["p01", "P1", "P001", "A-1"] {
        let out = tamer_lab(&headless_args("run", protocol, data_dir, script, id));
        assert!(!out.status.success(), "{id} was accepted");
        let err = String::from_utf8(out.stderr).unwrap();
        assert!(
            err.contains(&format!("participant id '{id}' has number 1"))
                && err.contains("participant 'P01' already has"),
            "{err}"
        );
        assert!(!data.join("short").join(id).exists(), "{id} left a folder");
    }
    tamer_lab_ok(&headless_args("run", protocol, data_dir, script, "P02"));
}

#[test]
fn printing_into_a_closed_pipe_ends_quietly() {
    use std::io::BufRead;
    use std::os::unix::process::ExitStatusExt;
    let protocol = format!("{ROOT}/study_protocols/mountain_car.json");
    // Far more lines than a pipe buffers, so the writer is still printing when `head` goes.
    let mut child = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args([
            "study",
            "plan",
            "--protocol",
            &protocol,
            "--participants",
            "200000",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.starts_with("mountain-car ("), "{first}");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.signal(), Some(libc::SIGPIPE), "{err}");
    assert_eq!(err, "");
}

#[test]
fn an_os_error_is_said_once() {
    let out = tamer_lab(&["study", "plan", "--protocol", "/nonexistent/protocol.json"]);
    assert!(!out.status.success());
    assert_eq!(
        String::from_utf8(out.stderr).unwrap(),
        "error: /nonexistent/protocol.json: No such file or directory (os error 2)\n"
    );
    let dir = tempfile::tempdir().unwrap();
    let protocol = short_protocol(dir.path(), 20, serde_json::json!({"episodes": 1}), 1, &[]);
    let script = dir.path().join("speaks.json");
    let speaks = serde_json::json!({
        "answers": {"sus": sus(3)},
        "blocks": {"nlp": {"events": [{"at": 1, "wav": "gone.wav"}]}}
    });
    std::fs::write(&script, speaks.to_string()).unwrap();
    let data = dir.path().join("data");
    let out = tamer_lab(&headless_args(
        "run",
        protocol.to_str().unwrap(),
        data.to_str().unwrap(),
        script.to_str().unwrap(),
        "P01",
    ));
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    assert!(
        err.contains("field `blocks.nlp.events[0].wav`: cannot open audio file ")
            && err.ends_with("gone.wav: No such file or directory (os error 2)\n"),
        "{err}"
    );
}
