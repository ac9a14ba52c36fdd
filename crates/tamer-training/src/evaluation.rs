//! Greedy evaluation from fixed starts, and what counts as solved.

use crate::TrainingError;
use crate::seeds::evaluation_episode;
use tamer_env::{EnvKind, Environment};
use tamer_learner::Learner;

/// Distance (m) within which a reach episode counts as a success at its end.
pub const REACH_SUCCESS_RADIUS: f64 = 0.05;

/// The evaluation of a policy.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Evaluation {
    /// Each episode's return, in order.
    pub returns: Vec<f64>,
    /// Mean return.
    pub mean_return: f64,
    /// Standard deviation of the returns.
    pub std_return: f64,
    /// Mean return of the first 20 episodes: the paper's agent score ("20 runs").
    pub agent_score: f64,
    /// Share of episodes ending within [`REACH_SUCCESS_RADIUS`] (the arm only).
    pub success_rate: Option<f64>,
}

impl Evaluation {
    /// MountainCar: mean return at or above the task's line (-110); the arm: at least 90%
    /// of episodes end at the goal.
    pub fn solved(&self, env: EnvKind, solved_mean_return: Option<f64>) -> bool {
        match env {
            EnvKind::Reach => self.success_rate.unwrap_or(0.0) >= 0.9,
            EnvKind::MountainCar => solved_mean_return.is_some_and(|line| self.mean_return >= line),
        }
    }
}

/// Runs `runs` greedy episodes of `learner` from the fixed evaluation starts.
pub fn evaluate(
    env: &mut dyn Environment,
    learner: &Learner,
    runs: u32,
) -> Result<Evaluation, TrainingError> {
    let reach = env.spec().id == EnvKind::Reach.id();
    let mut returns = Vec::with_capacity(runs as usize);
    let mut successes = 0u32;
    for run in 0..runs {
        let mut obs = env.reset(evaluation_episode(run), None)?;
        let mut total = 0.0;
        loop {
            let step = env.step(learner.greedy_action(&obs)?)?;
            total += step.reward;
            obs = step.observation;
            if step.done() {
                break;
            }
        }
        if reach && gripper_distance(&obs) <= REACH_SUCCESS_RADIUS {
            successes += 1;
        }
        returns.push(total);
    }
    let n = returns.len().max(1) as f64;
    let mean = returns.iter().sum::<f64>() / n;
    let var = returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n;
    let first = &returns[..returns.len().min(20)];
    Ok(Evaluation {
        mean_return: mean,
        std_return: var.sqrt(),
        agent_score: first.iter().sum::<f64>() / first.len().max(1) as f64,
        success_rate: reach.then(|| f64::from(successes) / n),
        returns,
    })
}

/// Gripper-to-goal distance from a reach observation (gripper xyz at 0..3, goal at 6..9).
pub fn gripper_distance(obs: &[f64]) -> f64 {
    (0..3)
        .map(|i| (obs[6 + i] - obs[i]).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_gripper_distance_is_euclidean_between_gripper_and_goal() {
        let mut obs = vec![0.0; 12];
        obs[..3].copy_from_slice(&[1.0, 2.0, 3.0]);
        obs[6..9].copy_from_slice(&[4.0, 6.0, 3.0]);
        // (3, 4, 0): 5.
        assert_eq!(gripper_distance(&obs), 5.0);
    }

    #[test]
    fn solved_is_the_line_for_the_car_and_ninety_percent_for_the_arm() {
        let e = |mean_return, success_rate| Evaluation {
            returns: vec![],
            mean_return,
            std_return: 0.0,
            agent_score: mean_return,
            success_rate,
        };
        assert!(e(-110.0, None).solved(EnvKind::MountainCar, Some(-110.0)));
        assert!(!e(-110.5, None).solved(EnvKind::MountainCar, Some(-110.0)));
        assert!(e(-30.0, Some(0.9)).solved(EnvKind::Reach, None));
        assert!(!e(-30.0, Some(0.89)).solved(EnvKind::Reach, None));
    }
}
