//! # Reach (a Fetch-Reach analogue: a 4-joint arm simulated with rapier3d)
//!
//! ## Description
//! An articulated arm stands on a table: a fixed base, a turret turning about the
//! vertical (joint 0), an upper arm (joint 1, shoulder), a forearm (joint 2, elbow),
//! a wrist (joint 3) and a two-finger gripper fixed to the wrist. The joints are
//! rapier3d multibody revolute joints with limits, each driven by a position servo
//! (a joint motor with stiffness and damping). The agent moves the gripper's *target*
//! a fixed Cartesian step at a time; a damped least-squares inverse-kinematics
//! controller on the arm's own kinematics turns the target into joint targets, and
//! the physics moves the arm. The task is to bring the gripper within 5 cm of a goal,
//! as in Gymnasium-Robotics' `FetchReach`.
//!
//! World frame: metres, z up, the table top at z = 0, the base at the origin, +x
//! pointing away from the base, +y to its left.
//!
//! ## Observation space
//! | index | meaning                 | min   | max  | unit |
//! |-------|-------------------------|-------|------|------|
//! | 0     | gripper x               | 0.20  | 0.75 | m    |
//! | 1     | gripper y               | -0.35 | 0.35 | m    |
//! | 2     | gripper z               | 0.00  | 0.55 | m    |
//! | 3     | gripper velocity x      | -3.0  | 3.0  | m/s  |
//! | 4     | gripper velocity y      | -3.0  | 3.0  | m/s  |
//! | 5     | gripper velocity z      | -3.0  | 3.0  | m/s  |
//! | 6     | goal x                  | 0.20  | 0.75 | m    |
//! | 7     | goal y                  | -0.35 | 0.35 | m    |
//! | 8     | goal z                  | 0.00  | 0.55 | m    |
//! | 9     | goal x - gripper x      | -0.55 | 0.55 | m    |
//! | 10    | goal y - gripper y      | -0.70 | 0.70 | m    |
//! | 11    | goal z - gripper z      | -0.55 | 0.55 | m    |
//!
//! Indices 9-11 repeat what 0-2 and 6-8 already hold, as the offset a person watching
//! sees ("a bit further left"). A network would otherwise have to learn the subtraction
//! from a few hundred feedback events; with it, "move towards the goal" is one sign per
//! axis. Their bounds are the workspace's width either way.
//! The gripper position is the tool centre point between the fingers. The position
//! bounds are the workspace box: the target box (below) widened by 5 cm for the
//! arm's tracking lag. Each target step moves the gripper at about 1.25 m/s on
//! average, and random play peaks at about 2.5 m/s per component, so the velocity
//! bound [`MAX_GRIPPER_SPEED`] is 3 m/s. The crate's tests check every bound over
//! 10,000 random steps; values are not clipped.
//!
//! ## Action space
//! | action | meaning                              |
//! |--------|--------------------------------------|
//! | 0      | move the target +x (away from base)  |
//! | 1      | move the target -x (towards base)    |
//! | 2      | move the target +y (left)            |
//! | 3      | move the target -y (right)           |
//! | 4      | move the target +z (up)              |
//! | 5      | move the target -z (down)            |
//! | 6      | hold                                 |
//!
//! [`ReachArm::action_direction`] gives each action's unit direction.
//!
//! ## Transition dynamics
//! One step is one control period (1/25 s by default):
//! ```text
//! target <- clip(target + step_size * direction(action), TARGET_LOW, TARGET_HIGH)
//! q_new  <- DLS-IK(q_cmd, target)        (damped least squares, limits enforced)
//! for s in 1..=substeps:                  (10 physics steps of 4 ms by default)
//!     servo reference <- q_cmd + (q_new - q_cmd) * s / substeps,
//!     servo velocity  <- (q_new - q_cmd) * control_hz
//!     rapier step (gravity -9.81 m/s^2 along z; 2 solver substeps of 2 ms)
//! q_cmd  <- q_new
//! ```
//! with `TARGET_LOW = (0.25, -0.30, 0.05)` and `TARGET_HIGH = (0.70, 0.30, 0.50)`.
//! The IK's secondary task (in the Jacobian's null space) keeps the gripper
//! pointing down where the arm can. The links are never placed by hand during an
//! episode: only the servos move them.
//!
//! ## Reward
//! Sparse (default, as FetchReach): -1 while the gripper is farther than
//! `success_radius` (0.05 m) from the goal, 0 within. Dense ([`ReachReward::Dense`]):
//! minus the distance in metres.
//!
//! ## Starting state
//! The arm starts settled (held for one second of simulated time) at the joint
//! angles that put the gripper at `(0.45, 0, 0.25)`, with the target there. The goal
//! is uniform in the cube of half-width `goal_half_width` (0.15 m) around that point,
//! drawn from a ChaCha8 stream seeded with the reset seed. `reset(seed, Some(&[gx,
//! gy, gz]))` sets the goal instead (it must lie in that cube). The start state does
//! not depend on the seed, so a seed fixes the whole episode given the actions.
//!
//! ## Episode end
//! Truncated after `max_episode_steps` (50) steps. As in FetchReach the task never
//! terminates by default; [`ReachConfig::terminate_on_success`] ends the episode
//! when the goal is reached instead.
//!
//! ## Arguments
//! [`ReachConfig`]: episode length, step size, control rate, physics steps per
//! control step and solver substeps per physics step, servo gains, goal cube,
//! success radius, reward kind and termination.

mod kinematics;
mod sim;
mod snapshot;

use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{
    ActionSpec, EnvError, EnvSpec, Environment, Observation, ObservationDim, Snapshot, StateField,
    Step,
};
use kinematics::{DlsIk, JOINTS};
pub use kinematics::{JointAngles, NUM_JOINTS};
use sim::{ArmSim, ServoGains};
pub use snapshot::{PartShape, ReachPart, ReachSnapshot};

const ENV_ID: &str = "reach";

/// The gripper's start position; the goal cube is centred on it.
pub(crate) const START_GRIPPER: [f64; 3] = [0.45, 0.0, 0.25];
/// Lower corner of the box the target is clamped to.
pub(crate) const TARGET_LOW: [f64; 3] = [0.25, -0.30, 0.05];
/// Upper corner of the box the target is clamped to.
pub(crate) const TARGET_HIGH: [f64; 3] = [0.70, 0.30, 0.50];
/// How far beyond the target box the gripper may lag or overshoot: the workspace
/// box (the observation bounds) is the target box widened by this, metres.
pub(crate) const WORKSPACE_MARGIN: f64 = 0.05;
/// The bound on each gripper velocity component in the observation, m/s.
pub(crate) const MAX_GRIPPER_SPEED: f64 = 3.0;
/// Simulated time the arm is held still before the start state is taken, seconds.
const SETTLE_SECONDS: f64 = 1.0;
/// The IK posture to start from when finding the start angles: elbow up, gripper down.
const START_GUESS: JointAngles = [0.0, 0.36, 1.70, 1.08];

/// The reward signal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReachReward {
    /// -1 while farther than the success radius from the goal, else 0 (FetchReach).
    #[default]
    Sparse,
    /// Minus the distance to the goal, metres.
    Dense,
}

/// Episode, controller and physics parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReachConfig {
    /// Steps before truncation (FetchReach: 50).
    pub max_episode_steps: u32,
    /// How far one move action shifts the target, metres.
    pub step_size: f64,
    /// Control steps per simulated second (FetchReach: 25).
    pub control_hz: f64,
    /// Physics steps per control step (collision detection runs once per step).
    pub physics_substeps: u32,
    /// Solver iterations per physics step; rapier's solver substeps, so each one
    /// integrates `1 / (control_hz * physics_substeps * solver_iterations)` seconds.
    pub solver_iterations: u32,
    /// Servo stiffness, 1/s^2 (acceleration-based: the servo's natural frequency is
    /// its square root, 80 rad/s by default).
    pub servo_stiffness: f64,
    /// Servo damping, 1/s (160 is critical damping for the default stiffness).
    pub servo_damping: f64,
    /// Half-width of the goal cube around [`START_GRIPPER`], metres.
    pub goal_half_width: f64,
    /// Distance within which the goal counts as reached, metres (FetchReach: 0.05).
    pub success_radius: f64,
    pub reward: ReachReward,
    /// End the episode when the goal is reached (FetchReach never does).
    pub terminate_on_success: bool,
}

impl Default for ReachConfig {
    fn default() -> Self {
        Self {
            max_episode_steps: 50,
            step_size: 0.05,
            control_hz: 25.0,
            physics_substeps: 10,
            solver_iterations: 2,
            servo_stiffness: 6400.0,
            servo_damping: 160.0,
            goal_half_width: 0.15,
            success_radius: 0.05,
            reward: ReachReward::Sparse,
            terminate_on_success: false,
        }
    }
}

impl ReachConfig {
    fn validate(&self) -> Result<(), EnvError> {
        let invalid = |field, reason: String| {
            Err(EnvError::InvalidConfig {
                env: ENV_ID,
                field,
                reason,
            })
        };
        if self.max_episode_steps == 0 {
            return invalid("max_episode_steps", "must be at least 1".into());
        }
        if self.physics_substeps == 0 {
            return invalid("physics_substeps", "must be at least 1".into());
        }
        if self.solver_iterations == 0 {
            return invalid("solver_iterations", "must be at least 1".into());
        }
        let positive = [
            ("step_size", self.step_size),
            ("control_hz", self.control_hz),
            ("servo_stiffness", self.servo_stiffness),
            ("goal_half_width", self.goal_half_width),
            ("success_radius", self.success_radius),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return invalid(field, format!("is {value}, must be a positive number"));
            }
        }
        if !(self.servo_damping.is_finite() && self.servo_damping >= 0.0) {
            return invalid(
                "servo_damping",
                format!("is {}, must be zero or positive", self.servo_damping),
            );
        }
        let room = (0..3)
            .map(|i| (START_GRIPPER[i] - TARGET_LOW[i]).min(TARGET_HIGH[i] - START_GRIPPER[i]))
            .fold(f64::INFINITY, f64::min);
        if self.goal_half_width > room {
            return invalid(
                "goal_half_width",
                format!(
                    "is {}, but the goal cube must fit in the target box: at most {room}",
                    self.goal_half_width
                ),
            );
        }
        Ok(())
    }
}

/// The joint angles that put the gripper at [`START_GRIPPER`].
pub(crate) fn start_joint_angles() -> JointAngles {
    let ik = DlsIk {
        max_iterations: 500,
        ..DlsIk::default()
    };
    ik.solve(START_GUESS, DVec3::from(START_GRIPPER)).q
}

/// The reach task; see the module documentation.
pub struct ReachArm {
    config: ReachConfig,
    spec: EnvSpec,
    sim: ArmSim,
    ik: DlsIk,
    /// The start posture's joint angles (the servos' first targets).
    q_start: JointAngles,
    /// The joint targets the servos were last sent to.
    q_cmd: JointAngles,
    target: DVec3,
    /// How far the last IK solve left the target (non-zero where the arm cannot
    /// put the gripper on the target, e.g. near the target box's far corners).
    ik_error: f64,
    goal: DVec3,
    gripper: DVec3,
    gripper_velocity: DVec3,
    elapsed_steps: u32,
}

impl Default for ReachArm {
    fn default() -> Self {
        Self::new(ReachConfig::default()).expect("default config is valid")
    }
}

impl ReachArm {
    /// Builds the arm and resets it with seed 0, so it can be stepped at once.
    pub fn new(config: ReachConfig) -> Result<Self, EnvError> {
        config.validate()?;
        let substep_dt = 1.0 / (config.control_hz * f64::from(config.physics_substeps));
        let q0 = start_joint_angles();
        let sim = ArmSim::new(
            &q0,
            substep_dt as f32,
            config.solver_iterations as usize,
            ServoGains {
                stiffness: config.servo_stiffness as f32,
                damping: config.servo_damping as f32,
            },
            (SETTLE_SECONDS / substep_dt).round() as usize,
        );
        let spec = spec(&config);
        let mut env = Self {
            config,
            spec,
            sim,
            ik: DlsIk::default(),
            q_start: q0,
            q_cmd: q0,
            target: DVec3::from(START_GRIPPER),
            ik_error: 0.0,
            goal: DVec3::from(START_GRIPPER),
            gripper: DVec3::from(START_GRIPPER),
            gripper_velocity: DVec3::ZERO,
            elapsed_steps: 0,
        };
        env.reset(0, None)?;
        Ok(env)
    }

    /// The unit Cartesian direction an action moves the target in (`[0, 0, 0]` for
    /// hold), so that a teacher can judge an action; `None` outside the action space.
    pub fn action_direction(action: usize) -> Option<[f64; 3]> {
        Some(match action {
            0 => [1.0, 0.0, 0.0],
            1 => [-1.0, 0.0, 0.0],
            2 => [0.0, 1.0, 0.0],
            3 => [0.0, -1.0, 0.0],
            4 => [0.0, 0.0, 1.0],
            5 => [0.0, 0.0, -1.0],
            6 => [0.0, 0.0, 0.0],
            _ => return None,
        })
    }

    /// The configuration the arm was built with.
    pub fn config(&self) -> &ReachConfig {
        &self.config
    }

    /// The gripper's (tool centre point's) position, metres.
    pub fn gripper(&self) -> [f64; 3] {
        self.gripper.to_array()
    }

    /// Where the controller is taking the gripper.
    pub fn target(&self) -> [f64; 3] {
        self.target.to_array()
    }

    /// The goal of the current episode.
    pub fn goal(&self) -> [f64; 3] {
        self.goal.to_array()
    }

    /// Gripper-to-goal distance, metres.
    pub fn distance(&self) -> f64 {
        (self.goal - self.gripper).length()
    }

    /// The measured joint angles, base to wrist, radians.
    pub fn joint_angles(&self) -> JointAngles {
        self.sim.joint_angles()
    }

    /// Each joint's `[min, max]` limit, radians.
    pub fn joint_limits() -> [[f64; 2]; NUM_JOINTS] {
        JOINTS.map(|j| j.limits)
    }

    /// The workspace box `(low, high)`: the gripper stays inside it.
    pub fn workspace() -> ([f64; 3], [f64; 3]) {
        (
            TARGET_LOW.map(|v| v - WORKSPACE_MARGIN),
            TARGET_HIGH.map(|v| v + WORKSPACE_MARGIN),
        )
    }

    /// The goal cube `(low, high)` goals are drawn from.
    pub fn goal_cube(&self) -> ([f64; 3], [f64; 3]) {
        let h = self.config.goal_half_width;
        (START_GRIPPER.map(|v| v - h), START_GRIPPER.map(|v| v + h))
    }

    fn parse_goal(&self, start: &[f64]) -> Result<DVec3, EnvError> {
        let invalid = |reason: String| {
            Err(EnvError::InvalidStart {
                env: ENV_ID,
                reason,
            })
        };
        let [x, y, z] = *start else {
            return invalid(format!(
                "expected goal_x, goal_y, goal_z, got {} values",
                start.len()
            ));
        };
        let (low, high) = self.goal_cube();
        for (i, (axis, value)) in [("x", x), ("y", y), ("z", z)].into_iter().enumerate() {
            // A nanometre of slack, so that the cube's faces typed as decimals
            // (0.30 is 0.45 - 0.15 plus rounding) are accepted.
            if !(low[i] - 1e-9..=high[i] + 1e-9).contains(&value) {
                return invalid(format!(
                    "goal_{axis} {value} is outside the goal cube [{}, {}]",
                    low[i], high[i]
                ));
            }
        }
        Ok(DVec3::new(x, y, z))
    }

    fn read_gripper(&mut self) {
        let (position, velocity) = self.sim.tcp();
        self.gripper = position;
        self.gripper_velocity = velocity;
    }

    fn reward(&self, distance: f64) -> f64 {
        match self.config.reward {
            ReachReward::Sparse => sparse_reward(distance, self.config.success_radius),
            ReachReward::Dense => -distance,
        }
    }
}

/// FetchReach's sparse reward: -1 while farther than `radius`, 0 within.
fn sparse_reward(distance: f64, radius: f64) -> f64 {
    if distance > radius { -1.0 } else { 0.0 }
}

fn spec(config: &ReachConfig) -> EnvSpec {
    let action = |name, label| ActionSpec { name, label };
    let (low, high) = ReachArm::workspace();
    let position = |name, i: usize| ObservationDim {
        name,
        unit: "m",
        min: low[i],
        max: high[i],
    };
    let offset = |name, i: usize| ObservationDim {
        name,
        unit: "m",
        min: low[i] - high[i],
        max: high[i] - low[i],
    };
    let velocity = |name| ObservationDim {
        name,
        unit: "m/s",
        min: -MAX_GRIPPER_SPEED,
        max: MAX_GRIPPER_SPEED,
    };
    EnvSpec {
        id: ENV_ID,
        actions: vec![
            action("move_x_pos", "Move +x (away)"),
            action("move_x_neg", "Move -x (towards)"),
            action("move_y_pos", "Move +y (left)"),
            action("move_y_neg", "Move -y (right)"),
            action("move_z_pos", "Move +z (up)"),
            action("move_z_neg", "Move -z (down)"),
            action("hold", "Hold"),
        ],
        observation: vec![
            position("gripper_x", 0),
            position("gripper_y", 1),
            position("gripper_z", 2),
            velocity("gripper_vx"),
            velocity("gripper_vy"),
            velocity("gripper_vz"),
            position("goal_x", 0),
            position("goal_y", 1),
            position("goal_z", 2),
            offset("goal_dx", 0),
            offset("goal_dy", 1),
            offset("goal_dz", 2),
        ],
        start_state: "goal_x, goal_y, goal_z (default: uniform in the cube of half-width \
                      goal_half_width, 0.15 m, around the start gripper position (0.45, 0, 0.25))",
        max_episode_steps: config.max_episode_steps,
        solved_mean_return: None,
    }
}

impl Environment for ReachArm {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64, start: Option<&[f64]>) -> Result<Observation, EnvError> {
        self.goal = match start {
            Some(values) => self.parse_goal(values)?,
            None => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let h = self.config.goal_half_width;
                DVec3::from(START_GRIPPER.map(|c| c + rng.random_range(-h..=h)))
            }
        };
        self.sim.reset();
        self.q_cmd = self.q_start;
        self.target = DVec3::from(START_GRIPPER);
        self.ik_error = 0.0;
        self.elapsed_steps = 0;
        self.read_gripper();
        Ok(self.observation())
    }

    fn step(&mut self, action: usize) -> Result<Step, EnvError> {
        let direction =
            Self::action_direction(action).ok_or_else(|| self.spec.action_error(action))?;
        self.target = (self.target + DVec3::from(direction) * self.config.step_size)
            .clamp(DVec3::from(TARGET_LOW), DVec3::from(TARGET_HIGH));
        let solution = self.ik.solve(self.q_cmd, self.target);
        let q_new = solution.q;
        self.ik_error = solution.error;
        let substeps = self.config.physics_substeps;
        let qdot: JointAngles =
            std::array::from_fn(|i| (q_new[i] - self.q_cmd[i]) * self.config.control_hz);
        for s in 1..=substeps {
            let fraction = f64::from(s) / f64::from(substeps);
            let reference: JointAngles =
                std::array::from_fn(|i| self.q_cmd[i] + (q_new[i] - self.q_cmd[i]) * fraction);
            self.sim.set_servo_targets(&reference, &qdot);
            self.sim.step();
        }
        self.q_cmd = q_new;
        self.elapsed_steps += 1;
        self.read_gripper();
        let distance = self.distance();
        Ok(Step {
            observation: self.observation(),
            reward: self.reward(distance),
            terminated: self.config.terminate_on_success && distance <= self.config.success_radius,
            truncated: self.elapsed_steps >= self.config.max_episode_steps,
        })
    }

    fn observation(&self) -> Observation {
        let (p, v, g) = (self.gripper, self.gripper_velocity, self.goal);
        let d = g - p;
        Observation::from_slice(&[p.x, p.y, p.z, v.x, v.y, v.z, g.x, g.y, g.z, d.x, d.y, d.z])
    }

    fn state_fields(&self) -> Vec<StateField> {
        let (p, v, g, t) = (self.gripper, self.gripper_velocity, self.goal, self.target);
        const JOINT_NAMES: [&str; NUM_JOINTS] = ["joint_0", "joint_1", "joint_2", "joint_3"];
        let mut fields = vec![
            ("gripper_x", p.x),
            ("gripper_y", p.y),
            ("gripper_z", p.z),
            ("gripper_vx", v.x),
            ("gripper_vy", v.y),
            ("gripper_vz", v.z),
            ("goal_x", g.x),
            ("goal_y", g.y),
            ("goal_z", g.z),
            ("distance", self.distance()),
        ];
        fields.extend(JOINT_NAMES.into_iter().zip(self.joint_angles()));
        fields.extend([
            ("target_x", t.x),
            ("target_y", t.y),
            ("target_z", t.z),
            ("ik_error", self.ik_error),
        ]);
        fields
    }

    fn snapshot(&self) -> Snapshot {
        Snapshot::Reach(ReachSnapshot {
            parts: self.sim.parts(),
            gripper: self.gripper(),
            target: self.target(),
            goal: self.goal(),
            success_radius: self.config.success_radius,
        })
    }

    fn elapsed_steps(&self) -> u32 {
        self.elapsed_steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sparse_reward_is_minus_one_outside_the_radius_only() {
        assert_eq!(sparse_reward(0.051, 0.05), -1.0);
        assert_eq!(sparse_reward(0.05, 0.05), 0.0);
        assert_eq!(sparse_reward(0.0, 0.05), 0.0);
    }

    #[test]
    fn the_simulated_links_sit_where_the_controller_thinks() {
        // After settling, the rapier gripper is where forward kinematics of the
        // measured angles puts it (to f32 precision), and within 5 mm of the start
        // target (the servos' gravity sag).
        let env = ReachArm::default();
        let q = env.joint_angles();
        let fk = kinematics::forward(&q).tcp;
        let gripper = DVec3::from(env.gripper());
        assert!(
            (fk - gripper).length() < 1e-5,
            "fk {fk} vs rapier {gripper}"
        );
        let sag = (gripper - DVec3::from(START_GRIPPER)).length();
        assert!(sag < 5e-3, "start sag {sag} m");
        let speed = DVec3::from_slice(&env.observation()[3..6]).length();
        assert!(speed < 1e-3, "start speed {speed} m/s");
    }

    #[test]
    fn the_start_angles_put_the_gripper_on_the_start_point_pointing_down() {
        let q = start_joint_angles();
        let pose = kinematics::forward(&q);
        assert!((pose.tcp - DVec3::from(START_GRIPPER)).length() < 1e-9);
        assert!((q[1] + q[2] + q[3] - std::f64::consts::PI).abs() < 1e-6);
    }
}
