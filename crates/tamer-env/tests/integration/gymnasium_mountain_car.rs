//! MountainCar against Gymnasium's own trajectories (fixtures/gymnasium_mountain_car.json,
//! written by fixtures/gymnasium_mountain_car.py with Gymnasium 1.2.2): the seeded start
//! state and every step of random, goal-reaching and wall-hitting action sequences.
use serde::Deserialize;
use tamer_env::{Environment, MountainCar, MountainCarBatch, MountainCarConfig};

#[derive(Deserialize)]
struct Reference {
    gymnasium: String,
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    label: String,
    seed: u64,
    start: [f64; 2],
    steps: Vec<RefStep>,
}

#[derive(Deserialize)]
struct RefStep {
    action: usize,
    position: f64,
    velocity: f64,
    reward: f64,
    terminated: bool,
    truncated: bool,
}

/// The bar; the implementation in fact matches to the last bit (asserted below).
const TOLERANCE: f64 = 1e-9;

fn reference() -> Reference {
    let text = include_str!("../fixtures/gymnasium_mountain_car.json");
    serde_json::from_str(text).expect("fixture parses")
}

#[test]
fn seeded_resets_start_where_gymnasium_starts() {
    let reference = reference();
    assert!(
        reference.gymnasium.starts_with('1'),
        "Gymnasium 1.x fixture"
    );
    let mut env = MountainCar::default();
    for case in &reference.cases {
        let obs = env.reset(case.seed, None).unwrap();
        assert_eq!(obs[0], case.start[0], "seed {}: start position", case.seed);
        assert_eq!(obs[1], 0.0);
    }
}

#[test]
fn every_step_matches_gymnasium() {
    let reference = reference();
    let mut env = MountainCar::default();
    let mut compared = 0;
    let mut worst: f64 = 0.0;
    for case in &reference.cases {
        env.reset(case.seed, Some(&case.start)).unwrap();
        for (i, expected) in case.steps.iter().enumerate() {
            let step = env.step(expected.action).unwrap();
            let where_ = format!("{} seed {} step {}", case.label, case.seed, i + 1);
            let error = (step.observation[0] - expected.position)
                .abs()
                .max((step.observation[1] - expected.velocity).abs());
            worst = worst.max(error);
            assert!(error < TOLERANCE, "{where_}: error {error}");
            assert_eq!(step.reward, expected.reward, "{where_}");
            assert_eq!(step.terminated, expected.terminated, "{where_}");
            assert_eq!(step.truncated, expected.truncated, "{where_}");
            compared += 1;
        }
    }
    // 9 random runs of 200 steps, 3 goal-reaching runs and one 200-step wall run.
    assert!(compared > 2300, "compared only {compared} steps");
    assert!(
        reference
            .cases
            .iter()
            .any(|c| c.steps.last().unwrap().terminated)
    );
    assert!(reference.cases.iter().any(|c| {
        c.steps
            .iter()
            .any(|s| s.position == -1.2 && s.velocity == 0.0)
    }));
    println!("{compared} steps compared, worst error {worst:e}");
    assert_eq!(
        worst, 0.0,
        "the f64 arithmetic follows Gymnasium operation for operation"
    );
}

/// All 13 cases at once in a [`MountainCarBatch`], one lane each, started by seed: every lane
/// follows its Gymnasium trajectory to the last bit and ends when Gymnasium's does.
#[test]
fn batch_lanes_match_gymnasium() {
    let reference = reference();
    let cases = &reference.cases;
    let mut batch = MountainCarBatch::new(MountainCarConfig::default(), cases.len()).unwrap();
    for (lane, case) in cases.iter().enumerate() {
        batch.reset_lane(lane, case.seed);
    }
    let longest = cases.iter().map(|c| c.steps.len()).max().unwrap();
    let mut compared = 0;
    for i in 0..longest {
        let actions: Vec<usize> = cases
            .iter()
            .map(|c| c.steps.get(i).map_or(1, |s| s.action))
            .collect();
        batch.step(&actions);
        for (lane, case) in cases.iter().enumerate() {
            let Some(expected) = case.steps.get(i) else {
                assert!(
                    batch.status()[lane].done(),
                    "{} ran past its end",
                    case.label
                );
                continue;
            };
            let state = batch.states()[lane];
            let where_ = format!("{} seed {} step {}", case.label, case.seed, i + 1);
            assert_eq!(state.position, expected.position, "{where_}");
            assert_eq!(state.velocity, expected.velocity, "{where_}");
            let status = batch.status()[lane];
            assert_eq!(status.terminated, expected.terminated, "{where_}");
            assert_eq!(status.truncated, expected.truncated, "{where_}");
            compared += 1;
        }
    }
    assert!(compared > 2300, "compared only {compared} steps");
}
