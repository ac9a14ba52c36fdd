//! Practice measures the participant's reaction delay, and the conditions credit a window
//! around it: a simulated teacher of known delay teaches through the real session.
use std::path::{Path, PathBuf};
use tamer_study::{Event, Protocol, Script, read_log, run_session};

fn protocols_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../study_protocols")
}

/// Practice of `practice_episodes` 200-step MountainCar episodes, then one deep-tamer
/// episode.
fn protocol(practice_episodes: u32) -> Protocol {
    let text = serde_json::json!({
        "id": "delay", "title": "delay",
        "domain": {"env": "mountain-car", "params": {"max_episode_steps": 200}},
        "step_rate_hz": 10.0, "seed": 5,
        "conditions": [{"condition": "deep-tamer"}],
        "order": {"policy": "fixed"},
        "practice": {"iterations": practice_episodes, "condition": "deep-tamer"},
        "training": {"episodes": 1},
        "evaluation": {"runs": 1},
        "pauses": {"key_pause_seconds": 2.0},
        "keys": {"ArrowUp": 2.0, "Right": 1.0, "Left": -1.0, "ArrowDown": -2.0},
        "microphone": "voice-activity",
        "questionnaires": {"pre": [], "post_condition": []}
    });
    Protocol::from_json(&text.to_string(), &protocols_dir().join("delay.json")).unwrap()
}

/// The fitted delay and the credited pairs of each feedback (practice, condition).
fn run(person: &str, practice_episodes: u32) -> (Option<f64>, Vec<usize>, Vec<usize>) {
    let dir = tempfile::tempdir().unwrap();
    let protocol = protocol(practice_episodes);
    let script =
        serde_json::json!({"blocks": {"default": {"teacher": {"person": person, "seed": 2}}}});
    let script =
        Script::from_json(&script.to_string(), &dir.path().join("s.json"), &protocol).unwrap();
    let log = run_session(protocol, dir.path(), "P01", &script).unwrap();
    let records = read_log(&log).unwrap().records;
    let out = dir.path().join("csv");
    tamer_study::export::export(dir.path(), &out, tamer_study::export::Recordings::Include)
        .unwrap();
    let sessions = std::fs::read_to_string(out.join("sessions.csv")).unwrap();
    let (header, row) = sessions.split_once('\n').unwrap();
    let column = header.split(',').position(|h| h == "reaction_delay");
    let column = column.unwrap_or_else(|| panic!("no reaction_delay in {header}"));
    let exported = row.trim_end().split(',').nth(column).unwrap().to_owned();
    let mut delay = None;
    let (mut practice, mut condition) = (Vec::new(), Vec::new());
    for r in records {
        match r.event {
            Event::ReactionDelayFitted { delay: d, .. } => delay = d,
            Event::Feedback {
                condition: c,
                credited_pairs,
                ..
            } => match c {
                None => practice.push(credited_pairs),
                Some(_) => condition.push(credited_pairs),
            },
            _ => {}
        }
    }
    let logged = delay.map(|d| d.to_string()).unwrap_or_default();
    assert_eq!(exported, logged, "sessions.csv carries the fitted delay");
    (delay, practice, condition)
}

#[test]
fn practice_fits_the_credit_window_to_the_teachers_reaction_delay() {
    // The expert reacts 0.25 s (sd 0.05) after a step is shown; at 10 steps/s the step it
    // judged is the one shown 0.15-0.25 s before its key press.
    let (delay, practice, condition) = run("expert", 3);
    let delay = delay.expect("practice gave enough feedback to fit");
    assert!((0.12..=0.28).contains(&delay), "expert delay {delay}");
    // Practice credits the paper's ten pairs; the condition a 0.3 s window: 3 or 4 pairs.
    assert!(practice.len() > 50, "{} practice events", practice.len());
    assert_eq!(practice.iter().skip(5).max(), Some(&10));
    assert!(!condition.is_empty());
    assert!(
        condition.iter().all(|&n| (1..=4).contains(&n)),
        "{condition:?}"
    );

    // The novice reacts 0.6 s (sd 0.2) after the step, and half as often: three episodes
    // of their feedback leave the fit to chance, so they practise the protocols' ten.
    let (novice, _, _) = run("novice", 10);
    let novice = novice.expect("fitted");
    assert!((0.4..=0.75).contains(&novice), "novice delay {novice}");
}
