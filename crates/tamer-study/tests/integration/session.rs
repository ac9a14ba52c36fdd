//! The session state machine on a virtual clock: pauses are exact, orders follow the plan,
//! forms are validated and scored into the log.
use std::path::{Path, PathBuf};
use tamer_learner::Condition;
use tamer_questionnaires::Answers;
use tamer_study::{
    Clock, Event, Input, Protocol, Record, Session, UtteranceEvent, VirtualClock, read_log, step,
};

fn protocols_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../study_protocols")
}

/// A small protocol: short episodes, one-episode evaluation, given conditions and forms.
fn protocol(
    conditions: &[&str],
    order: &str,
    pre: &[&str],
    post: &[&str],
    minutes: f64,
) -> Protocol {
    let conditions: Vec<serde_json::Value> = conditions
        .iter()
        .map(|c| serde_json::json!({"condition": c}))
        .collect();
    let text = serde_json::json!({
        "id": "test", "title": "test",
        "domain": {"env": "mountain-car", "params": {"max_episode_steps": 20}},
        "step_rate_hz": 10.0, "seed": 3,
        "conditions": conditions,
        "order": {"policy": order},
        "practice": {"iterations": 0, "condition": "deep-tamer"},
        "training": {"minutes": minutes},
        "evaluation": {"runs": 2},
        "pauses": {"key_pause_seconds": 2.0},
        "keys": {"ArrowUp": 1.0, "ArrowDown": -1.0},
        "microphone": "voice-activity",
        "questionnaires": {"pre": pre, "post_condition": post}
    });
    Protocol::from_json(&text.to_string(), &protocols_dir().join("test.json")).unwrap()
}

fn records(session: &Session) -> Vec<Record> {
    read_log(session.log_path()).unwrap().records
}

fn step_times(session: &Session) -> Vec<f64> {
    records(session)
        .into_iter()
        .filter(|r| matches!(r.event, Event::EnvStep { .. }))
        .map(|r| r.time)
        .collect()
}

/// Consent, then past the instructions: the first condition's training starts.
fn into_training(p: Protocol, dir: &Path, who: &str, clock: &mut VirtualClock) -> Session {
    let mut s = Session::start(p, dir, who, clock).unwrap();
    step(&mut s, Input::Consent(true), clock).unwrap();
    step(&mut s, Input::Continue, clock).unwrap();
    s
}

/// Ticks every 10 ms up to exactly `until`.
fn run_until(s: &mut Session, clock: &mut VirtualClock, until: f64) {
    while clock.now() < until {
        clock.advance_to((clock.now() + 0.01).min(until));
        step(s, Input::Tick, clock).unwrap();
    }
}

#[test]
fn no_step_within_the_pause_after_a_key() {
    let dir = tempfile::tempdir().unwrap();
    let mut clock = VirtualClock::default();
    let mut s = into_training(
        protocol(&["deep-tamer-pauses"], "fixed", &[], &[], 1.0),
        dir.path(),
        "P01",
        &mut clock,
    );
    run_until(&mut s, &mut clock, 1.234);
    step(&mut s, Input::Key("ArrowUp".into()), &clock).unwrap();
    run_until(&mut s, &mut clock, 5.0);
    let times = step_times(&s);
    // 10 Hz from 0: 0.0 .. 1.2 (13 steps), then nothing until 1.234 + 2 = 3.234.
    assert_eq!(times.iter().filter(|&&t| t < 1.234).count(), 13);
    assert!(
        times.iter().all(|&t| !(t > 1.234 && t < 3.234 - 1e-9)),
        "{times:?}"
    );
    let after: Vec<f64> = times.iter().copied().filter(|&t| t > 1.234).collect();
    assert!((after[0] - 3.234).abs() < 1e-9, "{after:?}");
    assert!((after[1] - 3.334).abs() < 1e-9, "{after:?}");
    let fb: Vec<_> = records(&s)
        .into_iter()
        .filter_map(|r| match r.event {
            Event::Feedback {
                value,
                feedback_time,
                credited_pairs,
                ..
            } => Some((value, feedback_time, credited_pairs)),
            _ => None,
        })
        .collect();
    assert_eq!(fb.len(), 1);
    assert_eq!(fb[0].0, 1.0);
    assert!((fb[0].1 - 1.234).abs() < 1e-9);
}

#[test]
fn no_step_between_speech_onset_and_scoring() {
    let dir = tempfile::tempdir().unwrap();
    let mut clock = VirtualClock::default();
    let mut s = into_training(
        protocol(&["nlp-pauses"], "fixed", &[], &[], 1.0),
        dir.path(),
        "P01",
        &mut clock,
    );
    run_until(&mut s, &mut clock, 2.05);
    step(
        &mut s,
        Input::Utterance(UtteranceEvent::SpeechStarted { onset: 2.05 }),
        &clock,
    )
    .unwrap();
    run_until(&mut s, &mut clock, 3.5);
    let scored = UtteranceEvent::Scored {
        transcript: "good job".into(),
        score: 1.5,
        onset: 2.05,
        end: 3.1,
    };
    step(&mut s, Input::Utterance(scored), &clock).unwrap();
    run_until(&mut s, &mut clock, 4.0);
    let times = step_times(&s);
    assert!(
        times.iter().all(|&t| !(t > 2.05 && t < 3.5 - 1e-9)),
        "{times:?}"
    );
    assert!(times.iter().any(|&t| (t - 3.5).abs() < 1e-9), "{times:?}");
    assert_eq!(times.iter().filter(|&&t| t < 2.05).count(), 21);
    let fb = records(&s).into_iter().find_map(|r| match r.event {
        Event::Feedback {
            value,
            feedback_time,
            transcript,
            ..
        } => Some((value, feedback_time, transcript)),
        _ => None,
    });
    assert_eq!(fb, Some((1.5, 2.05, Some("good job".into()))));
    // Keys give no feedback in a spoken condition.
    step(&mut s, Input::Key("ArrowUp".into()), &clock).unwrap();
    assert!(matches!(
        records(&s).last().unwrap().event,
        Event::Ignored { .. }
    ));
}

#[test]
fn conditions_follow_the_plan_and_end_in_evaluation() {
    let all = ["deep-tamer", "deep-tamer-pauses", "nlp", "nlp-pauses"];
    let p = protocol(&all, "latin-square", &[], &[], 0.05);
    let expected = p.order_for(2);
    let dir = tempfile::tempdir().unwrap();
    let mut clock = VirtualClock::default();
    let mut s = Session::start(p, dir.path(), "P02", &clock).unwrap();
    assert_eq!(s.order(), expected.as_slice());
    step(&mut s, Input::Consent(true), &clock).unwrap();
    for _ in 0..4 {
        step(&mut s, Input::Continue, &clock).unwrap(); // instructions
        let until = clock.now() + 3.1;
        run_until(&mut s, &mut clock, until); // 3 s of training
    }
    step(&mut s, Input::Continue, &clock).unwrap(); // debrief
    assert_eq!(s.outcome(), Some(tamer_study::Outcome::Finished));
    let recs = records(&s);
    let trained: Vec<Condition> = recs
        .iter()
        .filter_map(|r| match &r.event {
            Event::Evaluation {
                condition, returns, ..
            } => {
                assert_eq!(returns.len(), 2);
                Some(*condition)
            }
            _ => None,
        })
        .collect();
    assert_eq!(trained, expected);
    let seqs: Vec<u64> = recs.iter().map(|r| r.seq).collect();
    assert_eq!(seqs, (0..recs.len() as u64).collect::<Vec<_>>());
    // 3 s at 10 Hz: 30 or 31 steps per condition.
    let steps = recs
        .iter()
        .filter(|r| matches!(r.event, Event::EnvStep { .. }))
        .count();
    assert!((4 * 30..=4 * 31).contains(&steps), "{steps}");
}

#[test]
fn answers_are_validated_and_scored_into_the_log() {
    let p = protocol(&["deep-tamer"], "fixed", &["sus"], &[], 0.05);
    let dir = tempfile::tempdir().unwrap();
    let clock = VirtualClock::default();
    let mut s = Session::start(p, dir.path(), "P01", &clock).unwrap();
    step(&mut s, Input::Consent(true), &clock).unwrap();
    let mut answers: Answers = (1..=9).map(|i| (format!("sus{i}"), 3.0)).collect();
    step(&mut s, Input::Answers(answers.clone()), &clock).unwrap();
    let last = records(&s).pop().unwrap();
    match last.event {
        Event::AnswersRejected {
            instrument,
            problems,
        } => {
            assert_eq!(instrument, "sus");
            assert!(problems.contains("sus10"), "{problems}");
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        s.view(&clock).screen,
        tamer_study::Screen::Questionnaire {
            problems: Some(_),
            ..
        }
    ));
    answers.set("sus10", 3.0);
    step(&mut s, Input::Answers(answers), &clock).unwrap();
    let scored = records(&s).into_iter().find_map(|r| match r.event {
        Event::Questionnaire { scores, .. } => Some(scores),
        _ => None,
    });
    // All 3s: (3-1)*5 + (5-3)*5 = 20, times 2.5 = 50.
    assert_eq!(scored.unwrap().get("sus"), Some(50.0));
    assert!(matches!(
        s.view(&clock).screen,
        tamer_study::Screen::Instructions { .. }
    ));
}

/// The item ids of the form on screen, in the order it shows them.
fn form_order(s: &Session, clock: &VirtualClock) -> Vec<String> {
    let tamer_study::Screen::Questionnaire {
        instrument,
        item_order,
        ..
    } = s.view(clock).screen
    else {
        panic!("not on the form")
    };
    item_order
        .iter()
        .map(|&i| instrument.items[i].id.clone())
        .collect()
}

#[test]
fn tlx_pairs_are_shown_in_a_seeded_order_per_participant_and_logged() {
    let p = protocol(&["deep-tamer"], "fixed", &["nasa_tlx"], &[], 0.05);
    let dir = tempfile::tempdir().unwrap();
    let clock = VirtualClock::default();
    let shown = |who: &str| -> Vec<String> {
        let mut s = Session::start(p.clone(), dir.path(), who, &clock).unwrap();
        step(&mut s, Input::Consent(true), &clock).unwrap();
        form_order(&s, &clock)
    };
    let first = shown("P01");
    let second = shown("P02");
    // The 6 rating scales keep their places; the 15 pairs are permuted among theirs.
    assert_eq!(first.len(), 21);
    assert_eq!(first[..6], second[..6]);
    assert!(first[..6].iter().all(|id| !id.starts_with("pair_")));
    assert!(first[6..].iter().all(|id| id.starts_with("pair_")));
    let mut sorted = first[6..].to_vec();
    sorted.sort();
    sorted.dedup();
    assert_eq!(sorted.len(), 15);
    assert_ne!(first[6..], second[6..], "two participants, one pair order");
    // The same participant sees the same order again after a resume.
    let s = Session::resume(p.clone(), dir.path(), "P01", &clock, false).unwrap();
    assert_eq!(form_order(&s, &clock), first);
    // Submitting logs the order shown.
    let mut s = s;
    let text = std::fs::read_to_string(protocols_dir().join("scripts/mountain_car_headless.json"))
        .unwrap();
    let script: serde_json::Value = serde_json::from_str(&text).unwrap();
    let answers: tamer_questionnaires::Answers =
        serde_json::from_value(script["answers"]["nasa_tlx"].clone()).unwrap();
    step(&mut s, Input::Answers(answers), &clock).unwrap();
    let logged = records(&s).into_iter().find_map(|r| match r.event {
        Event::Questionnaire { item_order, .. } => Some(item_order),
        _ => None,
    });
    assert_eq!(logged.unwrap(), first);
}

#[test]
fn a_used_participant_id_is_refused_and_resume_continues() {
    let p = protocol(&["deep-tamer"], "fixed", &["sus"], &[], 0.05);
    let dir = tempfile::tempdir().unwrap();
    let clock = VirtualClock::default();
    let mut s = Session::start(p.clone(), dir.path(), "P01", &clock).unwrap();
    step(&mut s, Input::Consent(true), &clock).unwrap();
    drop(s);
    assert!(matches!(
        Session::start(p.clone(), dir.path(), "P01", &clock),
        Err(tamer_study::StudyError::ParticipantExists { .. })
    ));
    let s = Session::resume(p, dir.path(), "P01", &clock, false).unwrap();
    assert!(matches!(
        s.view(&clock).screen,
        tamer_study::Screen::Questionnaire { .. }
    ));
    assert!(matches!(
        records(&s).last().unwrap().event,
        Event::StageStarted { stage: 1, .. }
    ));
}

#[test]
fn resume_refuses_an_edited_protocol_unless_the_change_is_accepted_and_logged() {
    let p = protocol(&["deep-tamer"], "fixed", &["sus"], &[], 0.05);
    // The same protocol with a longer budget: another text, another hash.
    let edited = protocol(&["deep-tamer"], "fixed", &["sus"], &[], 0.5);
    assert_ne!(p.sha256(), edited.sha256());
    assert_eq!(p.sha256().len(), 64);
    let dir = tempfile::tempdir().unwrap();
    let clock = VirtualClock::default();
    let mut s = Session::start(p.clone(), dir.path(), "P01", &clock).unwrap();
    step(&mut s, Input::Consent(true), &clock).unwrap();
    match &records(&s)[0].event {
        Event::SessionStarted {
            protocol_sha256,
            protocol_text,
            ..
        } => {
            assert_eq!(protocol_sha256.as_deref(), Some(p.sha256().as_str()));
            assert_eq!(protocol_text.as_deref(), Some(p.text.as_str()));
        }
        other => panic!("the log starts with {other:?}"),
    }
    let log = s.log_path().to_owned();
    drop(s);
    let lines = std::fs::read_to_string(&log).unwrap().lines().count();
    let refused = Session::resume(edited.clone(), dir.path(), "P01", &clock, false);
    let Err(err) = refused else {
        panic!("an edited protocol was resumed")
    };
    assert!(matches!(
        err,
        tamer_study::StudyError::ProtocolChanged { .. }
    ));
    let message = err.to_string();
    assert!(message.contains("--accept-protocol-change"), "{message}");
    assert!(message.contains(&p.sha256()), "{message}");
    let after = std::fs::read_to_string(&log).unwrap().lines().count();
    assert_eq!(after, lines, "a refused resume writes nothing");
    // Accepted: the change and the new text are logged before the resumption.
    let s = Session::resume(edited.clone(), dir.path(), "P01", &clock, true).unwrap();
    let tail: Vec<Record> = records(&s).split_off(lines);
    match &tail[0].event {
        Event::ProtocolChangeAccepted { was, now, text } => {
            assert_eq!((was, now), (&p.sha256(), &edited.sha256()));
            assert_eq!(text, &edited.text);
        }
        other => panic!("expected the accepted change first, got {other:?}"),
    }
    assert!(matches!(tail[1].event, Event::SessionResumed { .. }));
    drop(s);
    // The accepted text is now the session's: it resumes without the flag, the old does not.
    drop(Session::resume(edited, dir.path(), "P01", &clock, false).unwrap());
    assert!(matches!(
        Session::resume(p, dir.path(), "P01", &clock, false),
        Err(tamer_study::StudyError::ProtocolChanged { .. })
    ));
}

#[test]
fn resume_in_training_restores_the_learner_after_the_last_episode() {
    // 20-step episodes at 10 Hz: 2 s each; the budget is 1 minute.
    let p = protocol(&["deep-tamer"], "fixed", &[], &[], 1.0);
    let dir = tempfile::tempdir().unwrap();
    let mut clock = VirtualClock::default();
    let mut s = into_training(p.clone(), dir.path(), "P01", &mut clock);
    for t in [0.55, 1.25, 2.45, 4.15, 4.95] {
        run_until(&mut s, &mut clock, t);
        step(&mut s, Input::Key("ArrowUp".into()), &clock).unwrap();
    }
    run_until(&mut s, &mut clock, 5.0); // 2.5 episodes: a crash here loses half an episode
    let before = records(&s);
    let last_time = before.last().unwrap().time;
    drop(s);
    let mut later = VirtualClock::default(); // a new process: its clock starts at 0
    let mut s = Session::resume(p, dir.path(), "P01", &later, false).unwrap();
    let after: Vec<Record> = records(&s).split_off(before.len());
    match &after[..] {
        [
            Record {
                event: Event::SessionResumed { stage: 2, .. },
                ..
            },
            Record {
                event: Event::StageStarted { stage: 2, .. },
                ..
            },
            Record {
                event:
                    Event::LearnerRestored {
                        stage: 2,
                        episodes: 2,
                        replayed_steps: 40,
                        replayed_feedback: 3,
                        mismatched_actions: 0,
                    },
                ..
            },
            Record {
                event:
                    Event::EnvStep {
                        episode: 2,
                        step: 1,
                        ..
                    },
                time,
                ..
            },
            ..,
        ] => assert_eq!(*time, last_time),
        other => panic!("{other:#?}"),
    }
    // The session clock goes on from the last logged time, and the budget from the training
    // time at the end of episode 1: its last step, due at 3.9 s, was taken on the 10 ms tick
    // at 3.9 s (the loop counts whole microseconds), so 60 - 3.9 = 56.1 s were left, and
    // 55.1 s one second later.
    run_until(&mut s, &mut later, 1.0);
    assert!((s.time(&later) - (last_time + 1.0)).abs() < 1e-9);
    let left = s.view(&later).time_left.unwrap();
    assert!((left - 55.1).abs() < 1e-6, "{left}");
    // The cut-off half episode (steps after the second episode end) is superseded.
    let all = records(&s);
    let gone = tamer_study::superseded(&all);
    let cut: Vec<u32> = all
        .iter()
        .zip(&gone)
        .filter_map(|(r, &g)| match r.event {
            Event::EnvStep { step, .. } if g => Some(step),
            _ => None,
        })
        .collect();
    let last_end = before
        .iter()
        .rposition(|r| matches!(r.event, Event::EpisodeEnded { .. }))
        .unwrap();
    let cut_off = before[last_end..]
        .iter()
        .filter(|r| matches!(r.event, Event::EnvStep { .. }))
        .count() as u32;
    assert!(cut_off >= 10, "{cut_off}"); // steps at 4.0 .. 5.0
    assert_eq!(cut, (1..=cut_off).collect::<Vec<u32>>());
}

#[test]
fn a_wordless_utterance_ends_the_speaking_halt() {
    let dir = tempfile::tempdir().unwrap();
    let mut clock = VirtualClock::default();
    let mut s = into_training(
        protocol(&["nlp-pauses"], "fixed", &[], &[], 1.0),
        dir.path(),
        "P01",
        &mut clock,
    );
    run_until(&mut s, &mut clock, 1.05);
    let started = UtteranceEvent::SpeechStarted { onset: 1.0 };
    step(&mut s, Input::Utterance(started), &clock).unwrap();
    run_until(&mut s, &mut clock, 2.0);
    let discarded = UtteranceEvent::Discarded {
        onset: 1.0,
        end: 1.4,
        reason: "no words".into(),
    };
    step(&mut s, Input::Utterance(discarded), &clock).unwrap();
    run_until(&mut s, &mut clock, 2.55);
    let times = step_times(&s);
    // 0.0 .. 1.0 (11 steps), halted from 1.05 to 2.0, then 2.0 .. 2.5 (6 steps).
    assert_eq!(times.len(), 17, "{times:?}");
    assert!(times.iter().all(|&t| !(t > 1.05 && t < 2.0 - 1e-9)));
    assert!(matches!(
        s.view(&clock).status,
        tamer_study::Status::Running
    ));
}

#[test]
fn the_consent_screen_says_whether_the_voice_is_kept() {
    for keep in [true, false] {
        let dir = tempfile::tempdir().unwrap();
        let mut p = protocol(&["nlp"], "fixed", &[], &[], 1.0);
        p.save_utterance_audio = keep;
        let clock = VirtualClock::default();
        let s = Session::start(p, dir.path(), "P01", &clock).unwrap();
        let tamer_study::Screen::Welcome { text } = s.view(&clock).screen else {
            panic!("the session opens on the consent screen")
        };
        let (said, not_said) = match keep {
            true => (
                tamer_study::protocol::AUDIO_KEPT_NOTICE,
                tamer_study::protocol::AUDIO_NOT_KEPT_NOTICE,
            ),
            false => (
                tamer_study::protocol::AUDIO_NOT_KEPT_NOTICE,
                tamer_study::protocol::AUDIO_KEPT_NOTICE,
            ),
        };
        assert!(text.ends_with(said), "{text}");
        assert!(!text.contains(not_said), "{text}");
        assert!(text.starts_with(&tamer_study::Texts::default().welcome));
    }
}

#[test]
fn a_recorded_utterance_is_saved_before_its_record_which_names_it() {
    // The committed clip as the detector would hand it over: speech from 0.25 s to 0.8465 s
    // of the clip, the clip starting 1.0 s into training.
    let clip = tamer_audio::load_wav(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/audio/good_job.wav"),
    )
    .unwrap();
    let utterance = |start: f64| tamer_audio::Utterance {
        samples: clip.samples.clone(),
        start,
        onset: start + 0.25,
        end: start + 0.8465,
        emitted_at: start + clip.duration(),
        pause: None,
    };
    for keep in [true, false] {
        let dir = tempfile::tempdir().unwrap();
        let mut clock = VirtualClock::default();
        let mut p = protocol(&["nlp"], "fixed", &[], &[], 1.0);
        p.save_utterance_audio = keep;
        let mut s = into_training(p, dir.path(), "P01", &mut clock);
        run_until(&mut s, &mut clock, 2.5);
        let u = utterance(1.0);
        let scored = UtteranceEvent::Scored {
            transcript: "good job".into(),
            score: 1.2,
            onset: u.onset,
            end: u.end,
        };
        step(&mut s, Input::Recorded(scored, u.into()), &clock).unwrap();
        let records = records(&s);
        let (seq, audio) = records
            .iter()
            .find_map(|r| match &r.event {
                Event::UtteranceScored { audio, .. } => Some((r.seq, audio.clone())),
                _ => None,
            })
            .unwrap();
        let folder = s.log_path().parent().unwrap().to_owned();
        if !keep {
            assert_eq!(audio, None);
            assert!(!folder.join("audio").exists());
            continue;
        }
        let audio = audio.unwrap();
        assert_eq!(audio, format!("audio/nlp-{seq:06}.wav"));
        let saved = tamer_audio::load_wav(folder.join(&audio)).unwrap();
        assert!((saved.duration() - 0.5965).abs() < 1.0 / 16_000.0);
        // Its samples are the clip's from the onset on, at 16-bit precision.
        let from = (0.25 * 16_000.0_f64).round() as usize;
        for (a, b) in saved.samples.iter().zip(&clip.samples[from..]) {
            assert!((a - b).abs() < 1e-4);
        }
    }
}
