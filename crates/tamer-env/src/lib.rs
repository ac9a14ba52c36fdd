//! The environments an agent is taught in, behind one Gymnasium-style interface.
//!
//! The learner, the study engine and the GUI see an environment only through
//! [`Environment`]: `reset` with a seed, `step` with a discrete action, the
//! [`EnvSpec`] (action labels for people, observation bounds for the learner), and a
//! plain-data [`Snapshot`] for the renderer, which never reaches into a simulation.
//!
//! - [`MountainCar`]: Gymnasium 1.x `MountainCar-v0`, step for step, seeds included;
//!   [`MountainCarBatch`] steps many of them side by side for sweeps.
//! - [`ReachArm`]: a Fetch-Reach analogue, an articulated arm simulated with rapier3d.

mod error;
mod mountain_car;
mod mountain_car_batch;
mod numpy_random;
mod observation;
mod reach;
mod registry;
mod spec;

pub use error::EnvError;
pub use mountain_car::{MountainCar, MountainCarConfig, MountainCarState};
pub use mountain_car_batch::{LaneStatus, MountainCarBatch};
pub use numpy_random::NumpyRandom;
pub use observation::{MAX_OBSERVATION_DIM, Observation};
pub use reach::{
    JointAngles, PartShape, ReachArm, ReachConfig, ReachPart, ReachReward, ReachSnapshot,
};
pub use registry::{Domain, EnvKind, make_env};
pub use spec::{ActionSpec, EnvSpec, ObservationDim};

/// What one call to [`Environment::step`] produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// The observation after the action.
    pub observation: Observation,
    /// The environment's reward for this transition.
    pub reward: f64,
    /// The task ended by reaching a terminal state (e.g. the car reached the flag).
    pub terminated: bool,
    /// The episode was cut off by its step limit, not by the task.
    pub truncated: bool,
}

impl Step {
    /// True when the episode is over for either reason.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// Plain data describing what to draw; the renderer needs nothing else.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Snapshot {
    /// The car on the hill `y = sin(3x)`.
    MountainCar {
        position: f64,
        velocity: f64,
        min_position: f64,
        max_position: f64,
        goal_position: f64,
    },
    /// The arm's bodies as world poses, plus the goal.
    Reach(reach::ReachSnapshot),
}

/// A named numeric field of the full simulation state, for traces and logs.
pub type StateField = (&'static str, f64);

/// The interface shared by every environment, after Gymnasium's `Env`.
///
/// Actions are indices into [`EnvSpec::actions`]. An environment must be reset
/// before it is stepped; stepping after the episode ended is allowed and continues
/// the dynamics (as Gymnasium does without its order-enforcing wrapper), but the
/// step counter keeps reporting truncation.
pub trait Environment: Send {
    /// The action labels, observation layout and bounds.
    fn spec(&self) -> &EnvSpec;

    /// Starts a new episode. The seed fixes all randomness of the episode;
    /// `start` overrides the sampled start state (its meaning is given by
    /// [`EnvSpec::start_state`]). Out-of-range start values are an error.
    fn reset(&mut self, seed: u64, start: Option<&[f64]>) -> Result<Observation, EnvError>;

    /// Applies one action. An index outside the action space is an error.
    fn step(&mut self, action: usize) -> Result<Step, EnvError>;

    /// The current observation (what the learner sees).
    fn observation(&self) -> Observation;

    /// The full state as named fields, for traces and study logs.
    fn state_fields(&self) -> Vec<StateField>;

    /// What to draw.
    fn snapshot(&self) -> Snapshot;

    /// Steps taken since the last reset.
    fn elapsed_steps(&self) -> u32;
}
