//! A simulated seed is the study's block with a simulated person in the chair: a headless
//! session whose script has a simulated teacher, and `tamer_training::simulation::run_seed`
//! with the same seed, condition and teacher, take the same actions, deliver the same
//! feedback (time, value, credited pairs) and score the same evaluation returns, bit for
//! bit, in all five conditions on both environments.
use std::path::{Path, PathBuf};
use tamer_env::EnvKind;
use tamer_learner::Condition;
use tamer_study::{Event, Protocol, Script, Session, VirtualClock, read_log, run_script};
use tamer_teacher::{BankRatingScorer, PersonModel, PhraseBank, oracle_for};
use tamer_training::simulation::{SimulationConfig, TraceEvent, run_seed};
use tamer_training::{ModelledSpeech, SpeechSeam, micros};

const PRACTICE_EPISODES: u32 = 3;
const TRAIN_EPISODES: u32 = 2;
const EVAL_RUNS: u32 = 5;
const PARTICIPANT: u32 = 7;
const SCORING_SECONDS: f64 = 0.3;

fn protocols_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../study_protocols")
}

fn protocol(env: EnvKind, condition: Condition) -> Protocol {
    let (env_id, rate, steps) = match env {
        EnvKind::MountainCar => ("mountain-car", 10.0, 200),
        EnvKind::Reach => ("reach", 4.0, 50),
    };
    let text = serde_json::json!({
        "id": "equivalence", "title": "equivalence",
        "domain": {"env": env_id, "params": {"max_episode_steps": steps}},
        "step_rate_hz": rate, "seed": 2021,
        "conditions": [{"condition": condition.id()}],
        "order": {"policy": "fixed"},
        "practice": {"iterations": PRACTICE_EPISODES, "unit": "episodes", "condition": "deep-tamer"},
        "training": {"episodes": TRAIN_EPISODES},
        "evaluation": {"runs": EVAL_RUNS},
        "pauses": {"key_pause_seconds": 2.0},
        "keys": {"ArrowUp": 1.0, "ArrowDown": -1.0, "PageUp": 2.0, "PageDown": -2.0},
        "microphone": "voice-activity",
        "questionnaires": {"pre": [], "post_condition": []}
    });
    Protocol::from_json(&text.to_string(), &protocols_dir().join("equivalence.json")).unwrap()
}

/// The training block's steps and feedback as the study logged them, in block time.
fn study_trace(env: EnvKind, condition: Condition) -> (Vec<TraceEvent>, Vec<f64>) {
    let dir = tempfile::tempdir().unwrap();
    let p = protocol(env, condition);
    let script = serde_json::json!({
        "scoring_seconds": SCORING_SECONDS,
        "blocks": {"default": {"teacher": {
            "person": "expert", "scorer": "bank", "min_gap_seconds": 0.0
        }}}
    });
    let script = Script::from_json(&script.to_string(), &dir.path().join("s.json"), &p).unwrap();
    let mut clock = VirtualClock::default();
    let who = format!("P{PARTICIPANT:02}");
    let mut session = Session::start(p, dir.path(), &who, &clock).unwrap();
    run_script(
        &mut session,
        &mut clock,
        &script,
        None,
        Some(oracle_for(env)),
        &mut |_, _, _| {},
    )
    .unwrap();
    let records = read_log(session.log_path()).unwrap().records;
    let mut origin = None;
    let mut trace = Vec::new();
    let mut returns = Vec::new();
    for r in &records {
        match &r.event {
            Event::EnvStep {
                condition: Some(_),
                episode,
                action,
                ..
            } => {
                let origin = *origin.get_or_insert(r.time);
                trace.push(TraceEvent::Step {
                    time: micros(r.time - origin),
                    episode: *episode,
                    action: *action,
                });
            }
            Event::Feedback {
                condition: Some(_),
                value,
                feedback_time,
                credited_pairs,
                ..
            } => {
                let origin = origin.expect("a step comes first");
                trace.push(TraceEvent::Feedback {
                    time: micros(r.time - origin),
                    value: *value,
                    credited_from: micros(feedback_time - origin),
                    credited_pairs: *credited_pairs,
                });
            }
            Event::Advice {
                condition: Some(_),
                action,
                advice_time,
                credited_pairs,
                ..
            } => {
                let origin = origin.expect("a step comes first");
                trace.push(TraceEvent::Advice {
                    time: micros(r.time - origin),
                    action: *action,
                    credited_from: micros(advice_time - origin),
                    credited_pairs: *credited_pairs,
                });
            }
            Event::Evaluation { returns: r, .. } => returns = r.clone(),
            _ => {}
        }
    }
    (trace, returns)
}

fn simulated_trace(env: EnvKind, condition: Condition) -> (Vec<TraceEvent>, Vec<f64>) {
    let p = protocol(env, condition);
    let mut config = SimulationConfig::preset(env, condition, PersonModel::expert());
    config.learner = p.learner_for(condition);
    config.protocol_seed = p.seed;
    config.practice = Some((
        p.practice.condition,
        p.practice_learner(),
        PRACTICE_EPISODES,
    ));
    config.train = tamer_training::Budget {
        episodes: Some(TRAIN_EPISODES),
        ..Default::default()
    };
    config.domain = p.domain.clone();
    config.eval_episodes = EVAL_RUNS;
    config.step_seconds = 1.0 / p.step_rate_hz;
    config.keys = p.keys.clone();
    config.trace = true;
    let timing = tamer_study::modelled_speech_timing(SCORING_SECONDS);
    let mut seam = || -> Result<Box<dyn SpeechSeam + Send>, String> {
        Ok(Box::new(ModelledSpeech::new(
            BankRatingScorer(PhraseBank::builtin()),
            timing,
        )))
    };
    let result = run_seed(
        &config,
        oracle_for(env),
        u64::from(PARTICIPANT),
        &mut seam,
        &mut || {},
    )
    .unwrap();
    (result.trace, result.eval.returns)
}

fn check(env: EnvKind, condition: Condition) {
    let (study, study_returns) = study_trace(env, condition);
    let (simulated, simulated_returns) = simulated_trace(env, condition);
    let feedback = study
        .iter()
        .filter(|e| matches!(e, TraceEvent::Feedback { .. }))
        .count();
    // Two episodes were trained, and the expert gave feedback in them.
    assert!(study.len() > 2 * feedback, "{env:?} {condition:?}");
    assert!(
        feedback >= 5,
        "{env:?} {condition:?}: only {feedback} feedback events"
    );
    let advice = (study.iter())
        .filter(|e| matches!(e, TraceEvent::Advice { .. }))
        .count();
    if condition == Condition::NlpAdvice {
        // The expert advises on half of what it says (the arm's two short episodes hear
        // few phrases).
        assert!(advice >= 2, "{env:?}: only {advice} pieces of advice");
    } else {
        assert_eq!(advice, 0, "{env:?} {condition:?}");
    }
    if let Some(i) = study.iter().zip(&simulated).position(|(a, b)| a != b) {
        panic!(
            "{env:?} {condition:?}: event {i} differs: study {:?}, simulated {:?}",
            study[i], simulated[i]
        );
    }
    assert_eq!(study.len(), simulated.len(), "{env:?} {condition:?}");
    assert_eq!(study_returns.len(), EVAL_RUNS as usize);
    assert_eq!(study_returns, simulated_returns, "{env:?} {condition:?}");
}

#[test]
fn mountain_car_deep_tamer_is_the_same_in_the_study_and_the_simulator() {
    check(EnvKind::MountainCar, Condition::DeepTamer);
}

#[test]
fn mountain_car_deep_tamer_pauses_is_the_same_in_the_study_and_the_simulator() {
    check(EnvKind::MountainCar, Condition::DeepTamerPauses);
}

#[test]
fn mountain_car_nlp_is_the_same_in_the_study_and_the_simulator() {
    check(EnvKind::MountainCar, Condition::Nlp);
}

#[test]
fn mountain_car_nlp_pauses_is_the_same_in_the_study_and_the_simulator() {
    check(EnvKind::MountainCar, Condition::NlpPauses);
}

#[test]
fn reach_deep_tamer_is_the_same_in_the_study_and_the_simulator() {
    check(EnvKind::Reach, Condition::DeepTamer);
}

#[test]
fn reach_deep_tamer_pauses_is_the_same_in_the_study_and_the_simulator() {
    check(EnvKind::Reach, Condition::DeepTamerPauses);
}

#[test]
fn reach_nlp_is_the_same_in_the_study_and_the_simulator() {
    check(EnvKind::Reach, Condition::Nlp);
}

#[test]
fn reach_nlp_pauses_is_the_same_in_the_study_and_the_simulator() {
    check(EnvKind::Reach, Condition::NlpPauses);
}

#[test]
fn mountain_car_nlp_advice_is_the_same_in_the_study_and_the_simulator() {
    check(EnvKind::MountainCar, Condition::NlpAdvice);
}

#[test]
fn reach_nlp_advice_is_the_same_in_the_study_and_the_simulator() {
    check(EnvKind::Reach, Condition::NlpAdvice);
}
