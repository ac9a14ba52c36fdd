//! A headless session killed with SIGKILL in the middle of a condition, then resumed: the
//! log written before the kill is kept byte for byte, the learner is restored exactly, and
//! every completed event is there once.
use crate::study_common;
use std::collections::BTreeMap;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use study_common::*;

/// Training episodes per condition. The kill comes 150 steps into the second condition,
/// and the session runs on while the test notices that, so the condition must be long
/// enough not to end first: with 4 episodes (250 steps to spare) it sometimes did.
const EPISODES: usize = 8;

#[test]
fn a_killed_session_resumes_without_losing_or_repeating_anything() {
    let dir = tempfile::tempdir().unwrap();
    // 4 conditions x 8 episodes of 100 steps, keys from a simulated expert teacher; no speech
    // (the crash path does not depend on it, and the test stays fast).
    let training = serde_json::json!({ "episodes": EPISODES });
    let protocol = short_protocol(dir.path(), 100, training, 2, &[]);
    let script = serde_json::json!({
        "answers": {"sus": sus(4)},
        "blocks": {"default": {"teacher": {"person": "expert", "seed": 9}}}
    });
    let script_path = dir.path().join("script.json");
    std::fs::write(&script_path, script.to_string()).unwrap();
    let data = dir.path().join("data");
    let log_path = data.join("short/P02/session.jsonl");
    let (protocol, data_dir, script) = (
        protocol.to_str().unwrap(),
        data.to_str().unwrap(),
        script_path.to_str().unwrap(),
    );
    let args = |command: &'static str| headless_args(command, protocol, data_dir, script, "P02");
    let mut child = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args(args("run"))
        .current_dir(ROOT)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill it 150 steps (an episode and a half) into the second condition.
    let started = Instant::now();
    loop {
        let text = std::fs::read_to_string(&log_path).unwrap_or_default();
        let second = text
            .match_indices("\"name\":\"training ")
            .nth(1)
            .map(|(i, _)| i);
        if let Some(i) = second
            && text[i..].matches("\"event\":\"env_step\"").count() >= 150
        {
            break;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the session ended before it could be killed"
        );
        assert!(started.elapsed() < Duration::from_secs(60), "no progress");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let before = std::fs::read(&log_path).unwrap();
    let kept = before.len() - before.iter().rev().take_while(|&&b| b != b'\n').count();
    let killed = log_lines_prefix(&before[..kept]);
    let interrupted = events(&killed, "stage_started").last().unwrap()["stage"].clone();
    let episodes_done = events(&killed, "episode_ended")
        .iter()
        .filter(|e| e["condition"] == killed_condition(&killed))
        .count();
    assert!((1..EPISODES).contains(&episodes_done), "{episodes_done}");

    let out = tamer_lab(&args("resume"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let after = std::fs::read(&log_path).unwrap();
    assert_eq!(
        &after[..kept],
        &before[..kept],
        "the log before the kill changed"
    );
    let log = log_lines(&log_path);
    let seqs: Vec<u64> = log.iter().map(|r| r["seq"].as_u64().unwrap()).collect();
    assert_eq!(seqs, (0..log.len() as u64).collect::<Vec<_>>());
    let times: Vec<f64> = log.iter().map(|r| f(&r["time"])).collect();
    assert!(
        times.windows(2).all(|w| w[1] >= w[0]),
        "the session clock went back"
    );

    let resumed = events(&log, "session_resumed");
    assert_eq!(resumed.len(), 1);
    assert_eq!(resumed[0]["stage"], interrupted);
    let restored = events(&log, "learner_restored");
    assert_eq!(restored.len(), 1);
    assert_eq!(restored[0]["stage"], interrupted);
    assert_eq!(restored[0]["episodes"], episodes_done);
    assert_eq!(restored[0]["replayed_steps"], 100 * episodes_done);
    assert_eq!(
        restored[0]["mismatched_actions"], 0,
        "the restored learner differs"
    );

    // Completed events, leaving out the cut-off episode's steps that were trained again:
    // each episode of each condition ends once, each stage completes once, one evaluation
    // and one SUS form per condition.
    let mut episode_ends: BTreeMap<(String, u64), usize> = BTreeMap::new();
    for e in events(&log, "episode_ended") {
        let key = (
            e["condition"].as_str().unwrap().to_owned(),
            e["episode"].as_u64().unwrap(),
        );
        *episode_ends.entry(key).or_default() += 1;
    }
    assert_eq!(episode_ends.len(), 4 * EPISODES, "{episode_ends:?}");
    assert!(episode_ends.values().all(|&n| n == 1), "{episode_ends:?}");
    let completed: Vec<u64> = events(&log, "stage_completed")
        .iter()
        .map(|e| e["stage"].as_u64().unwrap())
        .collect();
    // welcome, then per condition: instructions, training, sus; then the debrief.
    assert_eq!(completed, (0..14).collect::<Vec<_>>());
    assert_eq!(events(&log, "evaluation").len(), 4);
    assert_eq!(events(&log, "questionnaire").len(), 4);
    assert_eq!(events(&log, "session_finished").len(), 1);
    // The interrupted block's env steps: its done episodes, the cut-off part, then the
    // remaining episodes again from the restore point.
    let interrupted_steps = log
        .iter()
        .filter(|r| r["event"] == "env_step" && r["condition"] == killed_condition(&killed))
        .count();
    let cut_off = events(&killed, "env_step")
        .iter()
        .filter(|r| r["condition"] == killed_condition(&killed))
        .count()
        - 100 * episodes_done;
    assert_eq!(interrupted_steps, 100 * EPISODES + cut_off);

    // The export leaves the cut-off steps out: every episode of every condition, once each.
    let export = dir.path().join("export");
    study_export_ok(&data, &export);
    let episodes = std::fs::read_to_string(export.join("episodes.csv")).unwrap();
    assert_eq!(episodes.lines().count(), 1 + 4 * EPISODES, "{episodes}");
    let sessions = std::fs::read_to_string(export.join("sessions.csv")).unwrap();
    assert!(sessions.contains(",finished,1,"), "{sessions}");
}

fn log_lines_prefix(bytes: &[u8]) -> Vec<serde_json::Value> {
    std::str::from_utf8(bytes)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The condition whose training was running when the session was killed.
fn killed_condition(log: &[serde_json::Value]) -> serde_json::Value {
    let name = events(log, "stage_started").last().unwrap()["name"]
        .as_str()
        .unwrap()
        .to_owned();
    name.strip_prefix("training ").unwrap().into()
}
