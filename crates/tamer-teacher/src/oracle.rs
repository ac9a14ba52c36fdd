//! Oracles: what an ideal teacher thinks of an action, on the paper's [-2, 2] scale.

use std::sync::Arc;
use tamer_env::{EnvKind, MountainCarState, ReachArm, ReachConfig};

/// Judges one action in one observation: positive for good actions, negative for bad.
pub trait Oracle: Send + Sync {
    /// The verdict in [-2, 2].
    fn judge(&self, observation: &[f64], action: usize) -> f64;
}

/// Grid resolution and verdict scale of the MountainCar oracle.
#[derive(Clone, Debug, PartialEq)]
pub struct MountainCarOracleConfig {
    /// Grid points along position.
    pub positions: usize,
    /// Grid points along velocity.
    pub velocities: usize,
    /// An action this many steps worse than the best gets -2; the best gets +2, and the
    /// verdict is linear in the advantage in between (half of it scores 0).
    pub advantage_scale: f64,
}

impl Default for MountainCarOracleConfig {
    fn default() -> Self {
        Self {
            positions: 301,
            velocities: 301,
            advantage_scale: 1.0,
        }
    }
}

const MIN_POSITION: f64 = -1.2;
const MAX_POSITION: f64 = 0.6;
const MAX_SPEED: f64 = 0.07;

/// Where a transition lands on the grid: bilinear cell and fractions, or the goal.
#[derive(Clone, Copy)]
enum Landing {
    Goal,
    Cell { index: u32, fx: f32, fy: f32 },
}

/// The MountainCar oracle: the advantage of each action under the optimal policy,
/// computed by value iteration over the exact dynamics ([`MountainCarState::next`]) on a
/// fine grid with bilinear interpolation (reward -1 per step, undiscounted, 0 at the goal).
///
/// A hand rule like "push along the velocity" averages about -119 and cannot reach the
/// -110 "solved" line; this oracle's own greedy policy averages about -103.
pub struct MountainCarOracle {
    config: MountainCarOracleConfig,
    values: Vec<f64>,
}

impl MountainCarOracle {
    /// Runs value iteration until no value changes by more than 1e-9 (a second or two).
    pub fn new(config: MountainCarOracleConfig) -> Self {
        let (np, nv) = (config.positions, config.velocities);
        let mut landings = Vec::with_capacity(np * nv * 3);
        for i in 0..np {
            for j in 0..nv {
                let state = MountainCarState {
                    position: grid_value(i, np, MIN_POSITION, MAX_POSITION),
                    velocity: grid_value(j, nv, -MAX_SPEED, MAX_SPEED),
                };
                for action in 0..3 {
                    let (next, terminal) = state.next(action);
                    landings.push(if terminal {
                        Landing::Goal
                    } else {
                        locate(&config, next)
                    });
                }
            }
        }
        let mut values = vec![0.0f64; np * nv];
        for _sweep in 0..10_000 {
            let mut change = 0.0f64;
            for s in 0..np * nv {
                let best = (0..3)
                    .map(|a| -1.0 + interpolate(&values, nv, landings[s * 3 + a]))
                    .fold(f64::NEG_INFINITY, f64::max);
                change = change.max((best - values[s]).abs());
                values[s] = best;
            }
            if change < 1e-9 {
                break;
            }
        }
        Self { config, values }
    }

    /// Q(s, a): -1 plus the interpolated value of the exact next state.
    pub fn q_values(&self, position: f64, velocity: f64) -> [f64; 3] {
        let state = MountainCarState { position, velocity };
        std::array::from_fn(|a| {
            let (next, terminal) = state.next(a);
            if terminal {
                -1.0
            } else {
                -1.0 + interpolate(
                    &self.values,
                    self.config.velocities,
                    locate(&self.config, next),
                )
            }
        })
    }

    /// The optimal action (ties to the lowest index).
    pub fn best_action(&self, position: f64, velocity: f64) -> usize {
        let q = self.q_values(position, velocity);
        (0..3).fold(0, |best, a| if q[a] > q[best] { a } else { best })
    }
}

impl Oracle for MountainCarOracle {
    fn judge(&self, observation: &[f64], action: usize) -> f64 {
        let q = self.q_values(observation[0], observation[1]);
        let best = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let shortfall = ((best - q[action]) / self.config.advantage_scale).min(1.0);
        2.0 - 4.0 * shortfall
    }
}

fn grid_value(i: usize, n: usize, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * i as f64 / (n - 1) as f64
}

fn locate(config: &MountainCarOracleConfig, s: MountainCarState) -> Landing {
    let (np, nv) = (config.positions, config.velocities);
    let gx = (s.position - MIN_POSITION) / (MAX_POSITION - MIN_POSITION) * (np - 1) as f64;
    let gy = (s.velocity + MAX_SPEED) / (2.0 * MAX_SPEED) * (nv - 1) as f64;
    let ix = (gx.floor() as usize).min(np - 2);
    let iy = (gy.floor() as usize).min(nv - 2);
    Landing::Cell {
        index: (ix * nv + iy) as u32,
        fx: (gx - ix as f64) as f32,
        fy: (gy - iy as f64) as f32,
    }
}

fn interpolate(values: &[f64], nv: usize, landing: Landing) -> f64 {
    match landing {
        Landing::Goal => 0.0,
        Landing::Cell { index, fx, fy } => {
            let i = index as usize;
            let (fx, fy) = (f64::from(fx), f64::from(fy));
            let low = values[i] * (1.0 - fy) + values[i + 1] * fy;
            let high = values[i + nv] * (1.0 - fy) + values[i + nv + 1] * fy;
            low * (1.0 - fx) + high * fx
        }
    }
}

/// The reach oracle: what a person watching the arm approves of. The paper calls any move
/// that brings the gripper closer to the goal optimal; this oracle grades each move against
/// the best one, as the MountainCar oracle grades by advantage. For every action it takes
/// the distance to the goal after one step of `step_size` along the action's direction
/// (hold stays put); the closest gets +2, and each `step_size / 4` farther than that costs
/// 1, down to -2. So a move as good as the best is +2, one along a perpendicular axis when
/// the goal is far is -2, and at the goal holding is +2 while overshooting is not.
///
/// Grading by 2 cos(angle to the goal) alone never says that holding at the goal is right,
/// only that moves are less wrong, and a teacher grading that way trained the arm far
/// less well (RESULTS.md).
pub struct ReachOracle {
    /// Unit direction of each action ([0, 0, 0] for hold), from the environment.
    pub directions: Vec<[f64; 3]>,
    /// How far one move shifts the gripper's target, metres (the environment's step).
    pub step_size: f64,
}

impl ReachOracle {
    /// The distance to the goal after one step along `direction`, from the offset
    /// `to_goal` (goal minus gripper).
    fn distance_after(&self, to_goal: [f64; 3], direction: [f64; 3]) -> f64 {
        (0..3)
            .map(|i| (to_goal[i] - self.step_size * direction[i]).powi(2))
            .sum::<f64>()
            .sqrt()
    }
}

impl Oracle for ReachOracle {
    fn judge(&self, observation: &[f64], action: usize) -> f64 {
        let to_goal = [
            observation[6] - observation[0],
            observation[7] - observation[1],
            observation[8] - observation[2],
        ];
        let best = self
            .directions
            .iter()
            .map(|d| self.distance_after(to_goal, *d))
            .fold(f64::INFINITY, f64::min);
        let regret = self.distance_after(to_goal, self.directions[action]) - best;
        (2.0 - 4.0 * regret / self.step_size).clamp(-2.0, 2.0)
    }
}

/// The oracle for an environment; build it once and share it (MountainCar's value
/// iteration takes a second or two).
pub fn oracle_for(env: EnvKind) -> Arc<dyn Oracle> {
    match env {
        EnvKind::MountainCar => {
            Arc::new(MountainCarOracle::new(MountainCarOracleConfig::default()))
        }
        EnvKind::Reach => Arc::new(ReachOracle {
            directions: (0..7)
                .map(|a| ReachArm::action_direction(a).expect("the arm has 7 actions"))
                .collect(),
            step_size: ReachConfig::default().step_size,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tamer_env::{Environment, MountainCar};

    #[test]
    fn the_optimal_policy_solves_mountain_car_and_the_verdicts_rank_it_first() {
        let oracle = MountainCarOracle::new(MountainCarOracleConfig::default());
        let mut env = MountainCar::default();
        let mut total = 0.0;
        for seed in 0..100 {
            let mut obs = env.reset(seed, None).unwrap();
            loop {
                let action = oracle.best_action(obs[0], obs[1]);
                assert_eq!(oracle.judge(&obs, action), 2.0);
                let step = env.step(action).unwrap();
                total += step.reward;
                obs = step.observation;
                if step.done() {
                    break;
                }
            }
        }
        let mean = total / 100.0;
        assert!(mean >= -106.0, "optimal policy averages {mean}");
    }

    #[test]
    fn verdicts_lie_on_the_feedback_scale_and_punish_pushing_against_the_swing() {
        let oracle = MountainCarOracle::new(MountainCarOracleConfig::default());
        // Moving fast to the right on the right slope: pushing left is clearly bad.
        assert!(oracle.judge(&[0.0, 0.05], 0) < 0.0);
        assert_eq!(oracle.judge(&[0.0, 0.05], 2), 2.0);
        for p in [-1.1, -0.5, 0.0, 0.4] {
            for v in [-0.06, 0.0, 0.03] {
                for a in 0..3 {
                    let h = oracle.judge(&[p, v], a);
                    assert!((-2.0..=2.0).contains(&h));
                }
            }
        }
    }

    #[test]
    fn the_reach_oracle_grades_each_move_against_the_best() {
        let oracle = ReachOracle {
            directions: vec![
                [1.0, 0.0, 0.0],
                [-1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, -1.0, 0.0],
                [0.0, 0.0, 1.0],
                [0.0, 0.0, -1.0],
                [0.0, 0.0, 0.0],
            ],
            step_size: 0.05,
        };
        let assert_close =
            |got: f64, want: f64| assert!((got - want).abs() < 1e-6, "{got} != {want}");
        // Goal 0.3 m along +y from the gripper: +y leaves 0.25 m (the best, +2); hold
        // leaves 0.3 m, 0.05 m worse: 2 - 4 = -2; +x leaves sqrt(0.3^2 + 0.05^2) =
        // 0.304138 m, 0.054138 worse: -2 after clipping.
        let far = [0.4, 0.0, 0.2, 0.0, 0.0, 0.0, 0.4, 0.3, 0.2];
        assert_close(oracle.judge(&far, 2), 2.0);
        assert_close(oracle.judge(&far, 6), -2.0);
        assert_close(oracle.judge(&far, 0), -2.0);
        assert_close(oracle.judge(&far, 3), -2.0);
        // Goal 0.04 m along +x and 0.1 m along +y: +y leaves sqrt(0.04^2 + 0.05^2) =
        // 0.0640312 (best), +x leaves sqrt(0.01^2 + 0.1^2) = 0.1004988: regret 0.0364675,
        // verdict 2 - 4 * 0.0364675 / 0.05 = -0.917401.
        let near = [0.4, 0.0, 0.2, 0.0, 0.0, 0.0, 0.44, 0.1, 0.2];
        assert_close(oracle.judge(&near, 2), 2.0);
        assert_close(oracle.judge(&near, 0), -0.917_401);
        // At the goal holding is best and any move is 0.05 m worse.
        let there = [0.3, 0.1, 0.2, 0.0, 0.0, 0.0, 0.3, 0.1, 0.2];
        assert_close(oracle.judge(&there, 6), 2.0);
        assert_close(oracle.judge(&there, 0), -2.0);
        // 0.02 m short along +z: +z overshoots to 0.03 m, 0.01 m worse than holding:
        // 2 - 4 * 0.2 = 1.2.
        let short = [0.3, 0.1, 0.2, 0.0, 0.0, 0.0, 0.3, 0.1, 0.22];
        assert_close(oracle.judge(&short, 4), 1.2);
        assert_close(oracle.judge(&short, 6), 2.0);
    }
}
