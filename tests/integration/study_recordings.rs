//! Each utterance's audio kept beside the log: headless sessions play the committed
//! recordings through the voice detector, Whisper and the sentiment model; the test checks
//! the WAVs against the log's utterance records, `feedback.csv`'s `audio` column with and
//! without `--without-recordings`, a resume after a crash that left a WAV without its
//! record, and `study delete-participant`.
//!
//! Needs the speech models (`tamer-lab models install`).
use crate::study_common;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use study_common::*;

/// A voice detector frame: the detector's onsets and ends fall on frame edges.
const FRAME_S: f64 = 0.02;

/// The shipped mountain-car protocol with two conditions, one spoken and one with keys:
/// `seconds` of training each, 100-step episodes, one greedy run, SUS after each.
fn protocol(dir: &Path, seconds: f64, save_audio: Option<bool>) -> PathBuf {
    let path = short_protocol(
        dir,
        100,
        serde_json::json!({"minutes": seconds / 60.0}),
        1,
        &[],
    );
    let mut p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    p["conditions"] = serde_json::json!([{"condition": "nlp"}, {"condition": "deep-tamer"}]);
    if let Some(save) = save_audio {
        p["save_utterance_audio"] = save.into();
    }
    std::fs::write(&path, p.to_string()).unwrap();
    path
}

/// Five phrases in one clip, then one more, in the spoken condition; two keys in the other.
fn script(dir: &Path) -> PathBuf {
    let script = serde_json::json!({
        "answers": {"sus": sus(4)},
        "blocks": {
            "nlp": {"events": [{"at": 1.0, "wav": clip("multi_utterance.wav")},
                               {"at": 14.0, "wav": clip("good_job.wav")}]},
            "deep-tamer": {"events": [{"at": 2.0, "key": "ArrowUp"},
                                      {"at": 4.0, "key": "ArrowDown"}]}
        }
    });
    let path = dir.join("script.json");
    std::fs::write(&path, script.to_string()).unwrap();
    path
}

fn run(command: &str, protocol: &Path, data: &Path, script: &Path, who: &str) {
    tamer_lab_ok(&headless_args(
        command,
        protocol.to_str().unwrap(),
        data.to_str().unwrap(),
        script.to_str().unwrap(),
        who,
    ));
}

/// The log's utterance records (scored or discarded).
fn utterances(log: &[serde_json::Value]) -> Vec<&serde_json::Value> {
    log.iter()
        .filter(|r| r["event"] == "utterance_scored" || r["event"] == "utterance_discarded")
        .collect()
}

/// Every file under `dir` whose name ends in `.wav`.
fn wavs(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for entry in entries {
        let path = entry.unwrap().path();
        if path.is_dir() {
            out.extend(wavs(&path));
        } else if path.extension().is_some_and(|e| e == "wav") {
            out.push(path);
        }
    }
    out.sort();
    out
}

/// Each row of a CSV file as column name -> value.
fn rows(path: &Path) -> Vec<std::collections::BTreeMap<String, String>> {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = reader
        .headers()
        .unwrap()
        .iter()
        .map(str::to_owned)
        .collect();
    reader
        .records()
        .map(|r| {
            header
                .iter()
                .cloned()
                .zip(r.unwrap().iter().map(str::to_owned))
                .collect()
        })
        .collect()
}

#[test]
fn every_utterance_is_kept_as_a_wav_named_by_the_log_and_the_export_and_deleted_with_its_participant()
 {
    let dir = tempfile::tempdir().unwrap();
    let protocol = protocol(dir.path(), 24.0, None);
    let script = script(dir.path());
    let data = dir.path().join("data");
    run("run", &protocol, &data, &script, "P01");
    let folder = data.join("short/P01");
    let log = log_lines(&folder.join("session.jsonl"));

    // One WAV per utterance record, named by it, as long as the utterance.
    let heard = utterances(&log);
    assert_eq!(heard.len(), 6, "five phrases in one clip and one more");
    let files = wavs(&folder.join("audio"));
    assert_eq!(files.len(), heard.len(), "{files:?}");
    for record in &heard {
        let name = record["audio"]
            .as_str()
            .expect("the record names its audio");
        let seq = record["seq"].as_u64().unwrap();
        assert_eq!(name, format!("audio/nlp-{seq:06}.wav"));
        let audio = tamer_audio::load_wav(folder.join(name)).unwrap();
        assert_eq!((audio.source_rate, audio.source_channels), (16_000, 1));
        let spoken = f(&record["end"]) - f(&record["onset"]);
        assert!(
            (audio.duration() - spoken).abs() <= FRAME_S,
            "{name}: {} s of audio for {spoken} s of speech",
            audio.duration()
        );
    }

    // The export copies them and names them in feedback.csv; keys have no audio.
    let out = dir.path().join("export");
    let done = study_export(&data, &out, &[]);
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let feedback = rows(&out.join("feedback.csv"));
    let spoken: Vec<_> = feedback
        .iter()
        .filter(|r| r["source"] == "speech")
        .collect();
    let keys: Vec<_> = feedback.iter().filter(|r| r["source"] == "key").collect();
    assert_eq!(keys.len(), 2);
    assert!(keys.iter().all(|r| r["audio"].is_empty()));
    let scored = events(&log, "utterance_scored").len();
    assert_eq!(spoken.len(), scored, "each scored utterance gave feedback");
    let mut named: Vec<&str> = spoken.iter().map(|r| r["audio"].as_str()).collect();
    named.dedup();
    assert_eq!(named.len(), spoken.len(), "one recording per spoken row");
    for cell in &named {
        assert!(cell.starts_with("audio/short/P01/nlp-"), "{cell}");
        let copy = std::fs::read(out.join(cell)).unwrap();
        let original = std::fs::read(
            folder
                .join("audio")
                .join(Path::new(cell).file_name().unwrap()),
        );
        assert_eq!(copy, original.unwrap(), "{cell}");
    }
    assert_eq!(wavs(&out).len(), named.len());

    // The export holds each log whole, and the replay viewer finds the log's recordings in
    // the export's audio folder.
    let copied = out.join("sessions/short/P01/session.jsonl");
    assert_eq!(
        std::fs::read(&copied).unwrap(),
        std::fs::read(folder.join("session.jsonl")).unwrap()
    );
    let clips = tamer_gui::recording::Recording::open(&copied)
        .unwrap()
        .utterance_clips();
    assert_eq!(clips.len(), named.len());
    for clip in &clips {
        assert!(
            clip.path.starts_with(out.join("audio/short/P01")),
            "{}",
            clip.path.display()
        );
    }
    let codebook: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("codebook.json")).unwrap()).unwrap();
    let feedback_table = codebook["tables"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["file"] == "feedback.csv")
        .unwrap();
    let audio_entry = feedback_table["columns"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "audio")
        .unwrap();
    assert!(
        audio_entry["description"].as_str().unwrap().contains("WAV"),
        "{audio_entry}"
    );

    // Without recordings: the same rows, every audio cell empty, not one WAV.
    let shared = dir.path().join("shared");
    let done = study_export(&data, &shared, &["--without-recordings"]);
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let bare = rows(&shared.join("feedback.csv"));
    assert_eq!(bare.len(), feedback.len());
    assert!(bare.iter().all(|r| r["audio"].is_empty()));
    assert!(wavs(&shared).is_empty());
    // Nor beside an earlier export's recordings, where the folder would still hold voices.
    let refused = study_export(&data, &out, &["--without-recordings"]);
    assert!(!refused.status.success());
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(stderr.contains("earlier export's recordings"), "{stderr}");

    // Deleting P01: asked first, and a wrong answer deletes nothing.
    let other = dir.path().join("declined.json");
    std::fs::write(&other, serde_json::json!({"consent": false}).to_string()).unwrap();
    run("run", &protocol, &data, &other, "P02");
    let before = files_under(&folder);
    let delete = |extra: &[&str], answer: &str| {
        let mut args = vec![
            "study",
            "delete-participant",
            "--data-dir",
            data.to_str().unwrap(),
            "--protocol",
            protocol.to_str().unwrap(),
            "--participant",
            "P01",
        ];
        args.extend(extra);
        let mut child = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
            .args(&args)
            .current_dir(ROOT)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        use std::io::Write;
        child
            .stdin
            .take()
            .unwrap()
            .write_all(answer.as_bytes())
            .unwrap();
        child.wait_with_output().unwrap()
    };
    let kept = delete(&[], "yes\n");
    assert!(!kept.status.success());
    assert!(String::from_utf8_lossy(&kept.stderr).contains("nothing deleted"));
    assert_eq!(
        files_under(&folder),
        before,
        "a refused deletion removes nothing"
    );
    assert_eq!(before, 9, "log, lock, diagnostics and six recordings");
    let gone = delete(&[], "P01\n");
    let stdout = String::from_utf8_lossy(&gone.stdout);
    assert!(
        gone.status.success(),
        "{}",
        String::from_utf8_lossy(&gone.stderr)
    );
    // The log, its lock, the diagnostics file and the six recordings, each listed.
    assert!(stdout.contains("9 file(s)"), "{stdout}");
    assert!(stdout.contains("tamer-lab.log"), "{stdout}");
    assert!(stdout.contains("nlp-"), "{stdout}");
    assert!(!folder.exists());
    assert!(
        data.join("short/P02/session.jsonl").is_file(),
        "P02 is kept"
    );
    // Gone is gone: a second deletion finds nothing.
    let again = delete(&["--yes"], "");
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("no data of participant 'P01'"));
}

#[test]
fn a_protocol_that_keeps_no_audio_writes_none_and_the_export_has_empty_audio_cells() {
    let dir = tempfile::tempdir().unwrap();
    let protocol = protocol(dir.path(), 24.0, Some(false));
    let script = script(dir.path());
    let data = dir.path().join("data");
    run("run", &protocol, &data, &script, "P01");
    let log = log_lines(&data.join("short/P01/session.jsonl"));
    assert_eq!(utterances(&log).len(), 6);
    assert!(utterances(&log).iter().all(|r| r.get("audio").is_none()));
    assert!(!data.join("short/P01/audio").exists());
    let out = dir.path().join("export");
    assert!(study_export(&data, &out, &[]).status.success());
    let feedback = rows(&out.join("feedback.csv"));
    assert!(feedback.iter().any(|r| r["source"] == "speech"));
    assert!(feedback.iter().all(|r| r["audio"].is_empty()));
    assert!(wavs(&out).is_empty());
}

#[test]
fn a_resume_after_a_crash_between_a_wav_and_its_record_keeps_the_wav_and_carries_on() {
    let dir = tempfile::tempdir().unwrap();
    let protocol = protocol(dir.path(), 24.0, None);
    let script = script(dir.path());
    let data = dir.path().join("data");
    run("run", &protocol, &data, &script, "P01");
    let folder = data.join("short/P01");
    let path = folder.join("session.jsonl");
    // The crash: the last utterance's WAV is on disk, its record and all after it are not.
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let last = lines
        .iter()
        .rposition(|l| l.contains("\"event\":\"utterance_scored\""))
        .unwrap();
    let record: serde_json::Value = serde_json::from_str(lines[last]).unwrap();
    let orphan = folder.join(record["audio"].as_str().unwrap());
    let orphan_bytes = std::fs::read(&orphan).unwrap();
    let kept: String = lines[..last].iter().map(|l| format!("{l}\n")).collect();
    std::fs::write(&path, kept).unwrap();

    run("resume", &protocol, &data, &script, "P01");
    let log = log_lines(&path);
    assert_eq!(events(&log, "session_finished").len(), 1);
    assert_eq!(
        std::fs::read(&orphan).unwrap(),
        orphan_bytes,
        "the WAV is kept"
    );
    let named: Vec<PathBuf> = utterances(&log)
        .iter()
        .map(|r| folder.join(r["audio"].as_str().unwrap()))
        .collect();
    assert!(named.iter().all(|p| p.is_file()));
    assert!(!named.contains(&orphan), "no record names the orphan");
    let mut distinct = named.clone();
    distinct.sort();
    distinct.dedup();
    assert_eq!(distinct.len(), named.len());
    // Every record's WAV, and the one the crash left.
    assert_eq!(wavs(&folder.join("audio")).len(), named.len() + 1);
    // The export names only what the log names.
    let out = dir.path().join("export");
    assert!(study_export(&data, &out, &[]).status.success());
    let cells: Vec<String> = rows(&out.join("feedback.csv"))
        .into_iter()
        .filter(|r| r["source"] == "speech")
        .map(|r| r["audio"].clone())
        .collect();
    assert!(!cells.is_empty());
    assert!(cells.iter().all(|c| out.join(c).is_file()));
    let orphan_name = orphan.file_name().unwrap().to_str().unwrap();
    assert!(cells.iter().all(|c| !c.ends_with(orphan_name)));
}

#[test]
fn a_participant_whose_session_runs_cannot_be_deleted() {
    let dir = tempfile::tempdir().unwrap();
    // Long enough to be still running when the deletion is tried: keys from a teacher.
    let protocol = protocol(dir.path(), 36_000.0, None);
    let script = dir.path().join("teacher.json");
    std::fs::write(
        &script,
        serde_json::json!({
            "answers": {"sus": sus(4)},
            "blocks": {"default": {"teacher": {"person": "expert", "seed": 1, "scorer": "bank"}}}
        })
        .to_string(),
    )
    .unwrap();
    let data = dir.path().join("data");
    let mut child = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args(headless_args(
            "run",
            protocol.to_str().unwrap(),
            data.to_str().unwrap(),
            script.to_str().unwrap(),
            "P01",
        ))
        .current_dir(ROOT)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let log = data.join("short/P01/session.jsonl");
    let started = std::time::Instant::now();
    while !std::fs::read_to_string(&log)
        .unwrap_or_default()
        .contains("env_step")
    {
        assert!(started.elapsed().as_secs() < 60, "the session started");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let refused = tamer_lab(&[
        "study",
        "delete-participant",
        "--data-dir",
        data.to_str().unwrap(),
        "--protocol",
        "short",
        "--participant",
        "P01",
        "--yes",
    ]);
    let still_running = child.try_wait().unwrap().is_none();
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(still_running, "the session ran throughout");
    assert!(!refused.status.success());
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains(&format!("in use by process {}", child.id())),
        "{stderr}"
    );
    assert!(log.is_file(), "nothing was deleted");
}

/// Every file under `dir`, at any depth.
fn files_under(dir: &Path) -> usize {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|entry| {
            let path = entry.path();
            if path.is_dir() { files_under(&path) } else { 1 }
        })
        .sum()
}
