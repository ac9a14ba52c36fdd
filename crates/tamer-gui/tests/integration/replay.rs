//! The replay viewer on the log of a scripted demo session: at each time it is moved to,
//! the scene is the logged state then, the screen names the stage and the feedback so far,
//! and the log is left exactly as it was.

use crate::common;

use common::{harness, repo, scripted_demo_session};
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use tamer_env::Snapshot;
use tamer_gui::recording::Recording;
use tamer_gui::screens::replay::ReplayApp;
use tamer_study::{Event, read_log};

fn shows(h: &Harness<'static, ReplayApp>, text: &str) -> bool {
    h.query_all_by_label_contains(text).next().is_some()
}

#[test]
fn the_frame_at_a_time_shows_the_logged_state_at_that_time() {
    let data = tempfile::tempdir().unwrap();
    let (mut h, clock) = harness(
        &repo().join("study_protocols/demo.json"),
        data.path(),
        false,
    );
    let log = scripted_demo_session(&mut h, &clock);
    drop(h); // the session's worker lets go of the log
    let before = std::fs::read(&log).unwrap();
    let records = read_log(&log).unwrap().records;
    // Every step: its time and the observation its action was chosen in.
    let steps: Vec<(f64, Vec<f64>)> = records
        .iter()
        .filter_map(|r| match &r.event {
            Event::EnvStep { observation, .. } => Some((r.time, observation.clone())),
            _ => None,
        })
        .collect();
    let stage_start = |name: &str| {
        records
            .iter()
            .find_map(|r| match &r.event {
                Event::StageStarted { name: n, .. } if n == name => Some(r.time),
                _ => None,
            })
            .unwrap()
    };
    let keys: Vec<f64> = records
        .iter()
        .filter_map(|r| matches!(r.event, Event::Feedback { .. }).then_some(r.time))
        .collect();
    assert_eq!(keys.len(), 8, "5 presses in practice, 3 in deep-tamer");

    let recording = Recording::open(&log).unwrap();
    let mut r = Harness::builder()
        .with_size(egui::vec2(1280.0, 720.0))
        .build_ui_state(
            |ui, app: &mut ReplayApp| app.ui(ui),
            ReplayApp::headless(recording),
        );
    let practice = stage_start("practice");
    let training = stage_start("training deep-tamer");
    // Forward, backward (a fresh replay of the episode), inside the condition, and across
    // its episode boundary (200 steps at 10 Hz: the first episode's last step is shown at
    // 19.9 s, the next episode's start until its first step at 20.0 s).
    for t in [
        practice + 3.05,
        practice + 1.02,
        practice + 10.05,
        training + 0.55,
        training + 12.34,
        training + 19.95,
        training + 20.05,
    ] {
        r.state_mut().seek(t);
        r.run_steps(2);
        let scene = r.state().scene().expect("a training block at t");
        // On screen between two steps: the state after the last one, which is the
        // observation the next step's action was chosen in.
        let next = steps.iter().find(|s| s.0 > t).expect("a later step");
        let Snapshot::MountainCar {
            position, velocity, ..
        } = scene.snapshot
        else {
            panic!("the demo is mountain car")
        };
        assert_eq!([position, velocity], next.1[..], "state at t = {t}");
        assert_eq!(scene.mismatched, 0, "every replayed step matches the log");
    }
    assert!(shows(&r, "training deep-tamer"));
    // Just after deep-tamer's second key: two feedback events so far in the block.
    r.state_mut().seek(keys[6] + 0.5);
    r.run_steps(2);
    assert!(shows(&r, "Feedback so far: 2"), "HUD at the second key");
    assert!(shows(
        &r,
        &format!(
            "Last feedback +1.0 at 0:{:02}",
            (keys[6] - training).round() as u64
        )
    ));
    assert!(shows(&r, "Balance: +2 / -0"), "the dashboard as of then");
    // On the welcome screen there is no scene, only the stage.
    r.state_mut().seek(records[0].time + 1.0);
    r.run_steps(2);
    assert!(r.state().scene().is_none());
    assert!(shows(&r, "Welcome and consent"));
    drop(r);
    assert_eq!(std::fs::read(&log).unwrap(), before, "the log is untouched");
}

#[test]
fn a_missing_or_damaged_log_is_refused_naming_the_file_and_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("P09/session.jsonl");
    let e = Recording::open(&missing).err().unwrap().to_string();
    assert!(
        e.contains("P09/session.jsonl") && e.contains("pass a session.jsonl"),
        "{e}"
    );
    let damaged = dir.path().join("session.jsonl");
    std::fs::write(
        &damaged,
        "{\"seq\":0,\"time\":0.0,\"event\":\"consent_declined\"}\nnot json\n{}\n",
    )
    .unwrap();
    let e = Recording::open(&damaged).err().unwrap().to_string();
    assert!(
        e.contains("session.jsonl: line 2") && e.contains("backup copy"),
        "{e}"
    );
    std::fs::write(
        &damaged,
        "{\"seq\":0,\"time\":0.0,\"event\":\"consent_declined\"}\n",
    )
    .unwrap();
    let e = Recording::open(&damaged).err().unwrap().to_string();
    assert!(e.contains("not a session_started event"), "{e}");
}
