//! Lab Streaming Layer markers (`--lsl`, the `lsl` feature) received by a real LSL inlet:
//! pylsl's, on the liblsl its wheel ships, in a Python process of its own
//! (tests/fixtures/lsl_inlet.py).
//!
//! - A headless session's markers arrive, every one, in the log's order, each exactly the
//!   text `tamer_study::markers::marker_for` makes of its record and stamped at its session
//!   time plus the clock offset the log records.
//! - A session in the window runs on the real clock: there the stamps are the inlet's own
//!   clock, so each marker arrives within a fraction of a second of its stamp.
//! - Without a liblsl the session is refused before its log exists, with the fix.
//!
//! Needs pylsl under the user cache (`TAMER_LAB_FEATURES=lsl scripts/setup.sh` installs it
//! there, as scripts/test.sh does) and, for the window, Xvfb and the installed models.
#![cfg(feature = "lsl")]

use crate::xvfb;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;

use serde_json::Value;
use tamer_study::markers::marker_for;
use tamer_study::{Event, read_log};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Where setup installs pylsl (with numpy and its liblsl).
fn pylsl_dir() -> PathBuf {
    std::env::var_os("TAMER_LAB_PYLSL_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| dirs_cache().join("tamer-lab/lsl"))
}

fn dirs_cache() -> PathBuf {
    std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(std::env::var_os("HOME").unwrap()).join(".cache"))
}

/// The inlet process and the lines it prints, as they come.
struct Inlet {
    child: Child,
    lines: mpsc::Receiver<Value>,
}

impl Inlet {
    /// Listens for the stream `name` (each test its own, as tests run in parallel).
    fn start(name: &str, timeout_seconds: u32) -> Self {
        let dir = pylsl_dir();
        assert!(
            dir.join("pylsl").is_dir(),
            "no pylsl in {}: run TAMER_LAB_FEATURES=lsl scripts/setup.sh debug",
            dir.display()
        );
        let mut child = Command::new("python3")
            .arg(Path::new(ROOT).join("tests/fixtures/lsl_inlet.py"))
            .arg(name)
            .arg(timeout_seconds.to_string())
            .env("PYTHONPATH", &dir)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("python3 runs");
        let stdout = child.stdout.take().unwrap();
        let (send, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let line = line.unwrap();
                let value = serde_json::from_str(&line)
                    .unwrap_or_else(|e| panic!("inlet printed {line:?}: {e}"));
                if send.send(value).is_err() {
                    break;
                }
            }
        });
        Self { child, lines }
    }

    /// Every line the inlet printed before it exited: the stream's description first.
    fn finish(mut self) -> (Value, Vec<Value>) {
        let status = self.child.wait().unwrap();
        let mut lines: Vec<Value> = self.lines.try_iter().collect();
        assert!(status.success(), "the inlet failed: {lines:?}");
        assert!(!lines.is_empty(), "the inlet never connected");
        let stream = lines.remove(0);
        let markers = lines
            .into_iter()
            .filter(|l| l.get("lost").is_none())
            .collect();
        (stream, markers)
    }
}

/// The marker stream the log's provenance names, with its clock offset.
fn logged_stream(log: &Path) -> Value {
    let first = read_log(log).unwrap().records.remove(0);
    let Event::SessionStarted { provenance, .. } = first.event else {
        panic!("the log starts with {:?}", first.event);
    };
    serde_json::to_value(
        provenance
            .unwrap()
            .markers
            .expect("a marker stream is logged"),
    )
    .unwrap()
}

fn check_stream(stream: &Value, name: &str) {
    assert_eq!(stream["stream"], name);
    assert_eq!(stream["type"], "Markers");
    assert_eq!(stream["channel_count"], 1);
    // pylsl's cf_string.
    assert_eq!(stream["channel_format"], 3);
    let source = stream["source_id"].as_str().unwrap();
    assert!(
        source.starts_with(&format!("tamer-lab/{name}@")),
        "{source}"
    );
}

/// `study run --lsl` of the demo's headless script for P01, its logs under `data`.
fn headless_demo(data: &Path) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_tamer-lab"));
    command
        .args([
            "study",
            "run",
            "--headless",
            "--participant",
            "P01",
            "--lsl",
        ])
        .args(["--protocol", "study_protocols/demo.json"])
        .args(["--script", "study_protocols/scripts/demo_headless.json"])
        .arg("--data-dir")
        .arg(data)
        .current_dir(ROOT);
    command
}

#[test]
fn a_headless_sessions_markers_reach_a_real_inlet_in_order_and_stamped_by_the_logged_offset() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let name = "tamer-lab test headless";
    let inlet = Inlet::start(name, 60);
    let out = headless_demo(&data)
        .args(["--lsl-wait", "30", "--lsl-stream", name])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("LSL: a recorder is connected"), "{stderr}");
    let (stream, received) = inlet.finish();
    check_stream(&stream, name);

    let log = data.join("demo/P01/session.jsonl");
    let offered = logged_stream(&log);
    assert_eq!(offered["transport"], "lsl");
    assert_eq!(offered["source_id"], stream["source_id"]);
    let library = offered["library"].as_str().unwrap();
    assert!(library.starts_with("liblsl 1.18 ("), "{library}");
    let offset = offered["clock_offset"].as_f64().unwrap();

    let expected: Vec<_> = read_log(&log)
        .unwrap()
        .records
        .iter()
        .filter_map(marker_for)
        .collect();
    let texts: Vec<&str> = received
        .iter()
        .map(|m| m["marker"].as_str().unwrap())
        .collect();
    let expected_texts: Vec<&str> = expected.iter().map(|m| m.text.as_str()).collect();
    assert_eq!(texts, expected_texts);
    // The demo's key presses and utterances, and both conditions' episodes, are there. How
    // many depends on what the agent did, and so on every transcript and score: the same
    // session heard 18 utterances on one build machine and 17 on another (whisper.cpp
    // picks its kernels by CPU), so the test asks for floors well below the 295 presses
    // and 17 utterances of the machine it was last measured on.
    let count = |kind: &str| {
        received
            .iter()
            .filter(|m| {
                serde_json::from_str::<Value>(m["marker"].as_str().unwrap()).unwrap()["marker"]
                    == kind
            })
            .count()
    };
    assert!(count("key") >= 250, "{} key presses", count("key"));
    assert!(
        count("speech_onset") >= 12,
        "{} utterances",
        count("speech_onset")
    );
    assert_eq!(count("session_finished"), 1);
    assert!(count("episode_started") >= 2);
    for (marker, sent) in received.iter().zip(&expected) {
        let stamp = marker["timestamp"].as_f64().unwrap();
        assert!(
            (stamp - (sent.time + offset)).abs() < 1e-6,
            "{} stamped {stamp}, not {} + {offset}",
            sent.text,
            sent.time
        );
    }
}

#[test]
fn in_the_window_markers_are_stamped_on_the_inlets_own_clock() {
    let _window = xvfb::one_window_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let name = "tamer-lab test window";
    let inlet = Inlet::start(name, 60);
    xvfb::run_ok(
        xvfb::tamer_lab("1280x720")
            .args([
                "gui",
                "--participant",
                "P01",
                "--auto-advance",
                "--training-only",
            ])
            .args(["--no-microphone", "--no-speech", "--run-seconds", "12"])
            .args(["--lsl", "--lsl-wait", "30", "--lsl-stream", name])
            .arg("--data-dir")
            .arg(&data)
            .env("TAMER_LAB_CONFIG_DIR", dir.path().join("config"))
            .current_dir(ROOT),
    );
    let (stream, received) = inlet.finish();
    check_stream(&stream, name);
    let kinds: Vec<String> = received
        .iter()
        .map(|m| {
            serde_json::from_str::<Value>(m["marker"].as_str().unwrap()).unwrap()["marker"]
                .as_str()
                .unwrap()
                .to_owned()
        })
        .collect();
    assert_eq!(kinds.first().map(String::as_str), Some("session_started"));
    assert!(kinds.iter().any(|k| k == "stage_started"), "{kinds:?}");
    assert!(
        kinds.iter().filter(|k| *k == "episode_started").count() >= 1,
        "{kinds:?}"
    );
    let mut lags: Vec<f64> = received
        .iter()
        .map(|m| m["received"].as_f64().unwrap() - m["timestamp"].as_f64().unwrap())
        .collect();
    lags.sort_by(f64::total_cmp);
    eprintln!(
        "{} markers, stamp to receipt: median {:.2} ms, max {:.2} ms",
        lags.len(),
        1e3 * lags[lags.len() / 2],
        1e3 * lags[lags.len() - 1]
    );
    for marker in &received {
        let lag = marker["received"].as_f64().unwrap() - marker["timestamp"].as_f64().unwrap();
        assert!(
            (-0.01..0.5).contains(&lag),
            "{} arrived {lag:.3} s after its stamp",
            marker["marker"]
        );
    }
}

#[test]
fn without_a_liblsl_the_session_is_refused_before_its_log_exists() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let missing = dir.path().join("no/liblsl.so");
    let out = headless_demo(&data)
        .env("TAMER_LAB_LIBLSL", &missing)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains(&missing.display().to_string()), "{stderr}");
    assert!(stderr.contains("pip install --target"), "{stderr}");
    assert!(stderr.contains("TAMER_LAB_LIBLSL"), "{stderr}");
    assert!(!data.join("demo/P01/session.jsonl").exists());
}
