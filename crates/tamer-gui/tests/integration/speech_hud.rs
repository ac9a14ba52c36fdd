//! A recorded utterance through the GUI's speech path (the same meter, voice detector,
//! Whisper transcriber and sentiment scorer as the microphone) on the training screen of a
//! language-with-pauses condition: the HUD says "Listening - paused" from the detected onset
//! until the utterance is scored, then shows the transcript, its score and the flash.
//!
//! Needs the installed models (`tamer-lab models install`; CI installs them).

use crate::common;

use common::{click, harness, repo, shows, sync};
use tamer_gui::Command;
use tamer_study::{Event, FeedbackSource, Status, read_log};

#[test]
fn recorded_utterance_pauses_then_shows_transcript_and_score() {
    let dir = tempfile::tempdir().unwrap();
    let protocol = tamer_gui::window::training_only_protocol(
        &repo().join("study_protocols/demo.json"),
        dir.path(),
    )
    .unwrap();
    // One language-with-pauses condition.
    let mut value: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&protocol).unwrap()).unwrap();
    value["conditions"] = serde_json::json!([{"condition": "nlp-pauses"}]);
    value["microphone"] = serde_json::json!("voice-activity");
    std::fs::write(&protocol, value.to_string()).unwrap();

    let (mut h, clock) = harness(&protocol, &dir.path().join("data"), true);
    // Wait (wall clock) for Whisper and the encoder to load on the speech thread.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    loop {
        let p = sync(&mut h);
        match &p.speech {
            tamer_gui::worker::SpeechState::Ready => break,
            tamer_gui::worker::SpeechState::Unavailable(why) => {
                panic!("speech models unavailable: {why}")
            }
            _ => assert!(std::time::Instant::now() < deadline, "models load in 2 min"),
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    click(&mut h, "Start session");
    click(&mut h, "I agree: continue");
    click(&mut h, "Continue");
    assert!(shows(&h, "Give feedback by speaking."));
    assert!(shows(&h, "Last heard: nothing yet"));

    let wav = repo().join("assets/audio/good_job.wav");
    h.state_mut().worker_mut().send(Command::PlayRecording(wav));
    // Walk the virtual clock through the clip in 50 ms steps (speech "good job" from 0.25 s
    // to 0.84 s of the clip); record when the HUD first says it is listening.
    let mut listening_at = None;
    for i in 1..=40 {
        clock.advance(0.05);
        let p = sync(&mut h);
        if listening_at.is_none() && shows(&h, "Listening - paused") {
            listening_at = Some(i as f64 * 0.05);
            assert!(matches!(
                p.view.as_ref().unwrap().status,
                Status::PausedWhileSpeaking { .. }
            ));
        }
    }
    let listening_at = listening_at.expect("the HUD showed Listening - paused");
    assert!(
        (0.25..=0.6).contains(&listening_at),
        "speech detected soon after its 0.25 s onset, at {listening_at} s"
    );
    // The clock stands still while Whisper works (wall time); the HUD keeps saying it is
    // paused until the score arrives.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(90);
    let heard = loop {
        let p = sync(&mut h);
        if let Some(heard) = p.heard.clone() {
            break heard;
        }
        assert!(shows(&h, "Listening - paused"), "paused while scoring");
        assert!(std::time::Instant::now() < deadline, "scored within 90 s");
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let Some(feedback) = heard.feedback.clone() else {
        panic!("the clip was not scored: {heard:?}")
    };
    assert!(
        feedback.transcript.to_lowercase().contains("good job"),
        "transcript {:?}",
        feedback.transcript
    );
    assert!(
        feedback.score > 0.0,
        "praise scores positive: {}",
        feedback.score
    );
    sync(&mut h);
    assert!(!shows(&h, "Listening - paused"), "running again");
    assert!(shows(
        &h,
        &format!("Last heard: \"{}\"", feedback.transcript)
    ));
    assert!(shows(
        &h,
        &format!("Score: {:+.2}", feedback.score.clamp(-2.0, 2.0))
    ));
    assert!(shows(
        &h,
        &format!("Feedback {:+.1} (speech)", feedback.score.clamp(-2.0, 2.0))
    ));

    let log = h.state().published().session.clone().unwrap().log_path;
    let spoken: Vec<(f64, f64)> = read_log(&log)
        .unwrap()
        .records
        .iter()
        .filter_map(|r| match &r.event {
            Event::Feedback {
                source: FeedbackSource::Speech,
                value,
                feedback_time,
                ..
            } => Some((*value, *feedback_time)),
            _ => None,
        })
        .collect();
    assert_eq!(spoken.len(), 1);
    assert_eq!(spoken[0].0, feedback.score.clamp(-2.0, 2.0));
    // Credited from the speech onset on the session clock (the clip started at the clock's
    // time when it was queued, 0).
    assert!((spoken[0].1 - feedback.onset).abs() < 1e-9);
    // The utterance's audio is kept beside the log, named by its record, as long as it.
    let kept: Vec<(String, f64)> = read_log(&log)
        .unwrap()
        .records
        .iter()
        .filter_map(|r| match &r.event {
            Event::UtteranceScored {
                audio, onset, end, ..
            } => Some((audio.clone().expect("named"), end - onset)),
            _ => None,
        })
        .collect();
    assert_eq!(kept.len(), 1);
    let wav = tamer_audio::load_wav(log.parent().unwrap().join(&kept[0].0)).unwrap();
    assert!(
        (wav.duration() - kept[0].1).abs() <= 0.02,
        "{} s of audio for {} s of speech",
        wav.duration(),
        kept[0].1
    );
}
