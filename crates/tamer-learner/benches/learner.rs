//! The learner's hot paths: one minibatch update (MountainCar: 32 feedback windows of 10
//! credited pairs, k = 10 artificial states each: 3520 rows; the arm: its wider H on its
//! fitted 0.15 s windows) and greedy action selection.
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use tamer_env::{EnvKind, Environment, MountainCar, ReachArm};
use tamer_learner::{Condition, FeedbackEvent, Learner};

fn filled_learner() -> Learner {
    let env = MountainCar::default();
    // The nlp condition's MountainCar preset: until practice has fitted the window, its
    // credit is the paper's ten pairs.
    let mut config = Condition::Nlp.learner_preset(EnvKind::MountainCar);
    config.replay.update_on_feedback = false;
    let mut learner = Learner::new(config, env.spec(), 0).unwrap();
    for i in 0..400 {
        let t = i as f64 * 0.1;
        let x = -1.1 + 1.6 * (i as f64 / 400.0);
        let v = 0.06 * ((i as f64) * 0.37).sin();
        learner.record_step(&[x, v], i % 3, t).unwrap();
        if i >= 10 {
            learner
                .give_feedback(FeedbackEvent {
                    value: if i % 2 == 0 { 1.0 } else { -1.0 },
                    time: t,
                })
                .unwrap();
        }
    }
    learner
}

/// The arm's nlp preset, its window fitted to a 0.14 s teacher as practice fits the
/// expert, after 400 steps (4 a second) of moves cycling through all seven and a verdict
/// on each.
fn filled_arm_learner() -> Learner {
    let mut env = ReachArm::default();
    let mut config = Condition::Nlp.learner_preset(EnvKind::Reach);
    config.credit = config.credit.fitted_to(0.14);
    config.replay.update_on_feedback = false;
    let mut learner = Learner::new(config, env.spec(), 0).unwrap();
    let mut obs = env.reset(0, None).unwrap();
    for i in 0..400 {
        let t = i as f64 * 0.25;
        let action = (i * 5 + i / 7) % env.spec().actions.len();
        learner.record_step(&obs, action, t).unwrap();
        obs = env.step(action).unwrap().observation;
        learner
            .give_feedback(FeedbackEvent {
                value: if i % 2 == 0 { 1.0 } else { -1.0 },
                time: t + 0.14,
            })
            .unwrap();
    }
    learner
}

fn bench(c: &mut Criterion) {
    // As `tamer-lab` does at start (see the function's docs); criterion runs no other thread.
    unsafe { tamer_learner::prepare_process_for_small_networks(1) };
    let mut learner = filled_learner();
    c.bench_function(
        "minibatch update: 32 windows x 10 pairs x (1 + k=10)",
        |b| b.iter(|| black_box(learner.replay().unwrap())),
    );
    let obs = [-0.5, 0.01];
    c.bench_function("greedy action (MountainCar, 64x64 MLP)", |b| {
        b.iter(|| black_box(learner.greedy_action(black_box(&obs)).unwrap()))
    });
    let mut arm = filled_arm_learner();
    c.bench_function(
        "minibatch update: the arm's nlp preset (256x256 MLP)",
        |b| b.iter(|| black_box(arm.replay().unwrap())),
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
