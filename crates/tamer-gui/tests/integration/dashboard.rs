//! The experimenter's dashboard during a scripted demo session: every figure it shows is
//! recomputed here from the session log (and, for the teacher's consistency, from a learner
//! built afresh with the block's seed), and must be on screen as computed.

use crate::common;

use common::{click, harness, repo, scripted_demo_session, shows};
use tamer_learner::Learner;
use tamer_study::{Block, Event, Protocol, Record, read_log};
use tamer_training::seeds::RunSeeds;

/// The records of the stage named `name`, from its start to the next stage's.
fn stage<'a>(records: &'a [Record], name: &str) -> &'a [Record] {
    let start = records
        .iter()
        .position(|r| matches!(&r.event, Event::StageStarted { name: n, .. } if n == name))
        .unwrap_or_else(|| panic!("stage {name} in the log"));
    let end = records[start + 1..]
        .iter()
        .position(|r| matches!(r.event, Event::StageStarted { .. }))
        .map_or(records.len(), |i| start + 1 + i);
    &records[start..end]
}

fn feedback(records: &[Record]) -> Vec<(f64, f64)> {
    records
        .iter()
        .filter_map(|r| match r.event {
            Event::Feedback { value, .. } => Some((r.time, value)),
            _ => None,
        })
        .collect()
}

fn returns(records: &[Record]) -> Vec<f64> {
    records
        .iter()
        .filter_map(|r| match r.event {
            Event::EpisodeEnded { episode_return, .. } => Some(episode_return),
            _ => None,
        })
        .collect()
}

#[test]
fn dashboard_figures_equal_those_computed_from_the_log() {
    let data = tempfile::tempdir().unwrap();
    let protocol_file = repo().join("study_protocols/demo.json");
    let (mut h, clock) = harness(&protocol_file, data.path(), false);
    let log = scripted_demo_session(&mut h, &clock);
    // Ctrl+D does the same; the bar's button is what an experimenter sees.
    click(&mut h, "Dashboard");
    let published = h.state().published().clone();
    let now = published.now;
    let records = read_log(&log).unwrap().records;

    // The learning curve's figures: each block's episodes and last return.
    let practice = stage(&records, "practice");
    let training = stage(&records, "training deep-tamer");
    let practice_returns = returns(practice);
    let training_returns = returns(training);
    assert_eq!((practice_returns.len(), training_returns.len()), (1, 1));
    assert!(shows(
        &h,
        &format!(
            "practice: 1 episodes, last return {:.1}",
            practice_returns[0]
        )
    ));
    assert!(shows(
        &h,
        &format!(
            "training deep-tamer: 1 episodes, last return {:.1}",
            training_returns[0]
        )
    ));

    // Feedback of the block in progress: 3 events (up, up, down), 2 positive.
    let given = feedback(training);
    assert_eq!(
        given.iter().map(|f| f.1).collect::<Vec<_>>(),
        [1.0, 1.0, -1.0]
    );
    let started = training[0].time;
    let minutes = (now - started) / 60.0;
    let in_last_minute = given.iter().filter(|f| f.0 > now - 60.0).count();
    assert!(shows(
        &h,
        &format!(
            "Feedback: 3 ({:.1}/min), {in_last_minute} in the last minute",
            3.0 / minutes
        )
    ));
    assert!(shows(&h, "Balance: +2 / -1 (67% positive)"));

    // Consistency: every verdict has H's prediction; the figure counts agreeing signs.
    let block = published.stats.latest().unwrap();
    let predictions: Vec<f64> = block
        .feedback
        .iter()
        .map(|f| f.prediction.unwrap())
        .collect();
    let agreed = predictions
        .iter()
        .zip(&given)
        .filter(|(p, f)| **p * f.1 > 0.0)
        .count();
    let share = 100.0 * agreed as f64 / 3.0;
    assert!(shows(
        &h,
        &format!("Agrees with H: {agreed} of 3 ({share:.0}%), last 3: {share:.0}%")
    ));
    // The prediction is the learner's: before practice's first feedback the network has
    // not been trained, so a learner made with the block's seed predicts the same for the
    // pair that was on screen (the last step at or before the key press).
    let protocol = Protocol::load(&protocol_file).unwrap();
    let practice_block = Block::Practice(protocol.practice.condition);
    let env = protocol.domain.make().unwrap();
    let learner = Learner::new(
        protocol.learner_for(practice_block.condition()),
        env.spec(),
        RunSeeds::new(protocol.seed, 1)
            .block(practice_block)
            .learner(),
    )
    .unwrap();
    let first = feedback(practice)[0].0;
    let (observation, action) = practice
        .iter()
        .rev()
        .find_map(|r| match &r.event {
            Event::EnvStep {
                observation,
                action,
                ..
            } if r.time <= first => Some((observation.clone(), *action)),
            _ => None,
        })
        .unwrap();
    let expected = learner.predict(&observation).unwrap()[action];
    let practice_stats = &published.stats.blocks[0];
    assert_eq!(practice_stats.name, "practice");
    assert_eq!(practice_stats.feedback.len(), 5);
    assert_eq!(practice_stats.feedback[0].prediction, Some(expected));

    // Halts (none without pauses), time left of the 1.5-minute budget, the practice fit.
    assert!(shows(
        &h,
        "Halts: 0 after keys, 0 while speaking, 0 by the experimenter (0.0 s halted)"
    ));
    let left = (90.0 - (now - started)).round() as u64;
    assert!(shows(
        &h,
        &format!("Time left: {}:{:02}", left / 60, left % 60)
    ));
    let fit = records
        .iter()
        .find_map(|r| match r.event {
            Event::ReactionDelayFitted {
                delay,
                correlation,
                events,
            } => Some((delay, correlation, events)),
            _ => None,
        })
        .expect("practice fits the reaction delay");
    assert_eq!(fit.2, 5, "fitted from practice's 5 presses");
    let line = match fit {
        (Some(d), Some(r), n) => {
            format!("Reaction delay: {d:.2} s (r = {r:.2}, {n} practice events)")
        }
        (_, _, n) => format!(
            "Reaction delay: not measured ({n} practice events; the configured window is used)"
        ),
    };
    assert!(shows(&h, &line), "{line}");
    // No microphone in this run: nothing heard.
    assert!(shows(&h, "Utterances heard: 0, scored: 0"));
}
