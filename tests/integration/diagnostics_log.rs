//! Each session's diagnostics file: a headless spoken session writes `tamer-lab.log` beside
//! its `session.jsonl`, with the session's stages and whisper.cpp's own messages (its model
//! loading), which used to be thrown away. (tests/integration/gui_window.rs's window run does the same
//! for wgpu and winit; crates/tamer-logging's test covers the routing itself.)
use crate::study_common;
use study_common::*;

#[test]
fn a_spoken_session_keeps_whisper_cpp_and_its_stages_in_its_diagnostics_file() {
    let dir = tempfile::tempdir().unwrap();
    let protocol = short_protocol(dir.path(), 50, serde_json::json!({"minutes": 0.2}), 1, &[]);
    let mut p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&protocol).unwrap()).unwrap();
    p["conditions"] = serde_json::json!([{"condition": "nlp"}]);
    std::fs::write(&protocol, p.to_string()).unwrap();
    let script = serde_json::json!({
        "screen_seconds": 1.0,
        "answers": {"sus": sus(4)},
        "blocks": {"nlp": {"events": [{"at": 2.0, "wav": clip("good_job.wav")}]}}
    });
    let script_path = dir.path().join("script.json");
    std::fs::write(&script_path, script.to_string()).unwrap();
    let data = dir.path().join("data");
    tamer_lab_ok(&headless_args(
        "run",
        protocol.to_str().unwrap(),
        data.to_str().unwrap(),
        script_path.to_str().unwrap(),
        "P01",
    ));
    let folder = data.join("short/P01");
    let text = std::fs::read_to_string(folder.join("tamer-lab.log"))
        .expect("the session folder has its diagnostics file");
    let count = |needle: &str| text.lines().filter(|l| l.contains(needle)).count();
    assert!(
        count("whisper.cpp: whisper_model_load") >= 5,
        "whisper.cpp's model loading: {text}"
    );
    assert_eq!(count("session opened"), 1, "{text}");
    assert_eq!(
        count("stage started"),
        5,
        "welcome, instructions, training, SUS, debrief: {text}"
    );
    assert!(text.contains("name=training nlp"), "{text}");
    assert_eq!(count("session ended outcome=Finished"), 1, "{text}");
    // The study's record is untouched by it: every log line is still a record.
    for line in std::fs::read_to_string(folder.join("session.jsonl"))
        .unwrap()
        .lines()
    {
        serde_json::from_str::<serde_json::Value>(line).expect("a JSON record");
    }
}
