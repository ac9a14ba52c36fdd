//! # MountainCar (Gymnasium `MountainCar-v0`, step for step)
//!
//! ## Description
//! A car sits in a valley between two hills on the curve `y = sin(3x)`. Its engine
//! is too weak to drive up the right hill directly: it must rock back and forth to
//! build momentum and reach the flag at `x = 0.5`.
//!
//! ## Observation space
//! | index | meaning  | min   | max  | unit           |
//! |-------|----------|-------|------|----------------|
//! | 0     | position | -1.2  | 0.6  | position units |
//! | 1     | velocity | -0.07 | 0.07 | units per step |
//!
//! The state is kept in `f64`, as Gymnasium keeps it; Gymnasium rounds only the
//! observation it returns to `f32`, and this crate returns the `f64` state.
//!
//! ## Action space
//! | action | meaning         |
//! |--------|-----------------|
//! | 0      | accelerate left |
//! | 1      | do not push     |
//! | 2      | accelerate right|
//!
//! ## Transition dynamics
//! ```text
//! velocity <- clip(velocity + (action - 1) * force - cos(3 * position) * gravity, -0.07, 0.07)
//! position <- clip(position + velocity, -1.2, 0.6)
//! if position == -1.2 and velocity < 0: velocity <- 0      (an inelastic left wall)
//! ```
//! with `force = 0.001` and `gravity = 0.0025`.
//!
//! ## Reward
//! -1 for every step.
//!
//! ## Starting state
//! Position uniform in [-0.6, -0.4], velocity 0, drawn from the same NumPy stream
//! as Gymnasium's `reset(seed=seed)`, so a seed gives Gymnasium's start exactly.
//!
//! ## Episode end
//! Terminated when `position >= 0.5` and `velocity >= 0`; truncated after 200 steps
//! (Gymnasium's `TimeLimit`). Both can hold on the same step, as in Gymnasium.
//!
//! ## Arguments
//! [`MountainCarConfig`]: the step limit and the start range.

use crate::{
    ActionSpec, EnvError, EnvSpec, Environment, NumpyRandom, Observation, ObservationDim, Snapshot,
    StateField, Step,
};

const MIN_POSITION: f64 = -1.2;
const MAX_POSITION: f64 = 0.6;
const MAX_SPEED: f64 = 0.07;
const GOAL_POSITION: f64 = 0.5;
const GOAL_VELOCITY: f64 = 0.0;
const FORCE: f64 = 0.001;
const GRAVITY: f64 = 0.0025;
const ENV_ID: &str = "mountain-car";

/// Episode parameters; the defaults are Gymnasium's.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MountainCarConfig {
    /// Steps before truncation (Gymnasium: 200).
    pub max_episode_steps: u32,
    /// Lower end of the uniform start position (Gymnasium: -0.6).
    pub start_low: f64,
    /// Upper end of the uniform start position (Gymnasium: -0.4).
    pub start_high: f64,
}

impl Default for MountainCarConfig {
    fn default() -> Self {
        Self {
            max_episode_steps: 200,
            start_low: -0.6,
            start_high: -0.4,
        }
    }
}

impl MountainCarConfig {
    /// Checks the step limit and the start range; the error names the field.
    pub fn validate(&self) -> Result<(), EnvError> {
        let invalid = |field, reason: String| EnvError::InvalidConfig {
            env: ENV_ID,
            field,
            reason,
        };
        if self.max_episode_steps == 0 {
            return Err(invalid("max_episode_steps", "must be at least 1".into()));
        }
        let range = MIN_POSITION..=MAX_POSITION;
        for (field, value) in [
            ("start_low", self.start_low),
            ("start_high", self.start_high),
        ] {
            if !range.contains(&value) {
                return Err(invalid(
                    field,
                    format!("is {value}, must lie in [{MIN_POSITION}, {MAX_POSITION}]"),
                ));
            }
        }
        if self.start_low > self.start_high {
            return Err(invalid(
                "start_low",
                format!(
                    "is {} but must not exceed start_high {}",
                    self.start_low, self.start_high
                ),
            ));
        }
        Ok(())
    }
}

/// The full simulation state.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MountainCarState {
    pub position: f64,
    pub velocity: f64,
}

impl MountainCarState {
    /// One step of the dynamics; returns the next state and whether it is terminal.
    /// Kept free of the episode bookkeeping so that planners (the simulated
    /// teacher's value iteration) share the exact dynamics.
    #[inline]
    pub fn next(self, action: usize) -> (MountainCarState, bool) {
        self.next_given_cos(action, (3.0 * self.position).cos())
    }

    /// [`MountainCarState::next`] with `cos(3 * position)` already computed, so that a batch
    /// can compute all its lanes' cosines in one tight loop first (the cos is most of a step).
    #[inline]
    pub(crate) fn next_given_cos(self, action: usize, cos_3x: f64) -> (MountainCarState, bool) {
        // Gymnasium: `velocity += (action - 1) * force + cos(3 * position) * (-gravity)`;
        // the sum on the right is formed first, and the order matters to the last bit.
        let mut velocity = self.velocity + ((action as f64 - 1.0) * FORCE + cos_3x * (-GRAVITY));
        velocity = velocity.clamp(-MAX_SPEED, MAX_SPEED);
        let mut position = self.position + velocity;
        position = position.clamp(MIN_POSITION, MAX_POSITION);
        if position == MIN_POSITION && velocity < 0.0 {
            velocity = 0.0;
        }
        let terminated = position >= GOAL_POSITION && velocity >= GOAL_VELOCITY;
        (MountainCarState { position, velocity }, terminated)
    }
}

/// The start position Gymnasium's `reset(seed=seed)` draws under `config`'s start range.
pub(crate) fn start_position(config: &MountainCarConfig, seed: u64) -> f64 {
    NumpyRandom::new(seed).uniform(config.start_low, config.start_high)
}

/// Gymnasium's `MountainCar-v0`; see the module documentation.
#[derive(Clone, Debug)]
pub struct MountainCar {
    config: MountainCarConfig,
    spec: EnvSpec,
    state: MountainCarState,
    elapsed_steps: u32,
}

impl Default for MountainCar {
    fn default() -> Self {
        Self::new(MountainCarConfig::default()).expect("default config is valid")
    }
}

impl MountainCar {
    /// An environment with the given episode parameters.
    pub fn new(config: MountainCarConfig) -> Result<Self, EnvError> {
        config.validate()?;
        let spec = EnvSpec {
            id: ENV_ID,
            actions: vec![
                ActionSpec {
                    name: "push_left",
                    label: "Push left",
                },
                ActionSpec {
                    name: "no_push",
                    label: "Don't push",
                },
                ActionSpec {
                    name: "push_right",
                    label: "Push right",
                },
            ],
            observation: vec![
                ObservationDim {
                    name: "position",
                    unit: "position units",
                    min: MIN_POSITION,
                    max: MAX_POSITION,
                },
                ObservationDim {
                    name: "velocity",
                    unit: "units per step",
                    min: -MAX_SPEED,
                    max: MAX_SPEED,
                },
            ],
            start_state: "position [, velocity] (default: position uniform in [-0.6, -0.4], velocity 0)",
            max_episode_steps: config.max_episode_steps,
            solved_mean_return: Some(-110.0),
        };
        Ok(Self {
            config,
            spec,
            state: MountainCarState {
                position: -0.5,
                velocity: 0.0,
            },
            elapsed_steps: 0,
        })
    }

    /// The current state.
    pub fn state(&self) -> MountainCarState {
        self.state
    }

    /// The start position Gymnasium's `reset(seed=seed)` draws.
    pub fn start_position_for_seed(&self, seed: u64) -> f64 {
        start_position(&self.config, seed)
    }

    /// [`Environment::step`] without the dynamic dispatch or the bounds check's
    /// error value, for tight loops (benchmarks, simulated sweeps).
    ///
    /// # Panics
    /// If `action > 2`.
    #[inline]
    pub fn step_unchecked(&mut self, action: usize) -> Step {
        assert!(action < 3, "MountainCar action {action} out of range");
        let (state, terminated) = self.state.next(action);
        self.state = state;
        self.elapsed_steps += 1;
        Step {
            observation: self.observation(),
            reward: -1.0,
            terminated,
            truncated: self.elapsed_steps >= self.config.max_episode_steps,
        }
    }

    fn parse_start(start: &[f64]) -> Result<MountainCarState, EnvError> {
        let invalid = |reason: String| EnvError::InvalidStart {
            env: ENV_ID,
            reason,
        };
        let (position, velocity) = match *start {
            [position] => (position, 0.0),
            [position, velocity] => (position, velocity),
            _ => {
                return Err(invalid(format!(
                    "expected position [, velocity], got {} values",
                    start.len()
                )));
            }
        };
        if !(MIN_POSITION..=MAX_POSITION).contains(&position) {
            return Err(invalid(format!(
                "position {position} is outside [{MIN_POSITION}, {MAX_POSITION}]"
            )));
        }
        if !(-MAX_SPEED..=MAX_SPEED).contains(&velocity) {
            return Err(invalid(format!(
                "velocity {velocity} is outside [-{MAX_SPEED}, {MAX_SPEED}]"
            )));
        }
        Ok(MountainCarState { position, velocity })
    }
}

impl Environment for MountainCar {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64, start: Option<&[f64]>) -> Result<Observation, EnvError> {
        self.state = match start {
            Some(values) => Self::parse_start(values)?,
            None => MountainCarState {
                position: self.start_position_for_seed(seed),
                velocity: 0.0,
            },
        };
        self.elapsed_steps = 0;
        Ok(self.observation())
    }

    fn step(&mut self, action: usize) -> Result<Step, EnvError> {
        if action >= self.spec.num_actions() {
            return Err(self.spec.action_error(action));
        }
        Ok(self.step_unchecked(action))
    }

    #[inline]
    fn observation(&self) -> Observation {
        Observation::from_slice(&[self.state.position, self.state.velocity])
    }

    fn state_fields(&self) -> Vec<StateField> {
        vec![
            ("position", self.state.position),
            ("velocity", self.state.velocity),
        ]
    }

    fn snapshot(&self) -> Snapshot {
        Snapshot::MountainCar {
            position: self.state.position,
            velocity: self.state.velocity,
            min_position: MIN_POSITION,
            max_position: MAX_POSITION,
            goal_position: GOAL_POSITION,
        }
    }

    fn elapsed_steps(&self) -> u32 {
        self.elapsed_steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car_at(position: f64, velocity: f64) -> MountainCar {
        let mut env = MountainCar::default();
        env.reset(0, Some(&[position, velocity])).unwrap();
        env
    }

    #[test]
    fn one_step_matches_the_equations_worked_by_hand() {
        // From (-0.5, 0) pushing right: v = 0 + 0.001 - cos(-1.5) * 0.0025
        // cos(-1.5) = 0.0707372016677029, so v = 0.001 - 0.000176843004169257
        let mut env = car_at(-0.5, 0.0);
        let step = env.step(2).unwrap();
        let v = 0.001 - 0.070_737_201_667_702_9 * 0.0025;
        assert!((step.observation[1] - v).abs() < 1e-15);
        assert!((step.observation[0] - (-0.5 + v)).abs() < 1e-15);
        assert_eq!(step.reward, -1.0);
        assert!(!step.terminated && !step.truncated);
    }

    #[test]
    fn the_left_wall_stops_the_car() {
        // At -1.19 moving left at the speed limit the car hits -1.2 and stops dead.
        let mut env = car_at(-1.19, -0.07);
        let step = env.step(0).unwrap();
        assert_eq!(step.observation[0], -1.2);
        assert_eq!(step.observation[1], 0.0);
    }

    #[test]
    fn velocity_is_clipped_to_the_speed_limit() {
        let mut env = car_at(-0.5, 0.07);
        let step = env.step(2).unwrap();
        assert_eq!(step.observation[1], 0.07);
    }

    #[test]
    fn reaching_the_flag_terminates() {
        // 0.49 + 0.02 passes the flag at 0.5 while moving right.
        let mut env = car_at(0.49, 0.02);
        let step = env.step(1).unwrap();
        assert!(step.observation[0] >= 0.5);
        assert!(step.terminated);
    }

    #[test]
    fn episodes_are_truncated_after_200_steps() {
        let mut env = car_at(-0.5, 0.0);
        for i in 1..=200 {
            let step = env.step(1).unwrap();
            assert_eq!(step.truncated, i == 200, "step {i}");
        }
    }

    #[test]
    fn bad_actions_and_starts_are_errors_not_panics() {
        let mut env = MountainCar::default();
        env.reset(0, None).unwrap();
        assert!(matches!(
            env.step(3),
            Err(EnvError::ActionOutOfRange {
                action: 3,
                max: 2,
                ..
            })
        ));
        assert!(env.reset(0, Some(&[0.7])).is_err());
        assert!(env.reset(0, Some(&[0.0, 0.08])).is_err());
        assert!(env.reset(0, Some(&[])).is_err());
    }

    #[test]
    fn seeded_start_lies_in_the_start_range_and_repeats() {
        let env = MountainCar::default();
        for seed in 0..100 {
            let p = env.start_position_for_seed(seed);
            assert!((-0.6..-0.4).contains(&p), "seed {seed}: {p}");
            assert_eq!(p, env.start_position_for_seed(seed));
        }
    }
}
