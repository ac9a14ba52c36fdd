//! Many MountainCars stepped side by side on one core, for sweeps over seeds and policies.
//!
//! One car is latency-bound: each step's `cos(3 * position)` needs the previous step's
//! position, so a single trajectory runs at the speed of a chain of libm `cos` calls. Cars
//! that do not depend on each other overlap in the CPU's pipelines when their cosines are
//! taken in one loop, which is what [`MountainCarBatch`] does before the rest of the step.
//! Every lane is the exact [`MountainCar`](crate::MountainCar) (the same
//! [`MountainCarState::next`], bit for bit); only the bookkeeping is shared. The reward is
//! MountainCar's -1 for every step a lane runs.
//!
//! Lanes do not reset themselves: a lane whose episode ended stays done (its steps are
//! skipped and report the end again) until [`MountainCarBatch::reset_lane`], so a sweep
//! decides what each lane runs next.

use crate::mountain_car::start_position;
use crate::{EnvError, MountainCarConfig, MountainCarState};

/// How one lane's step ended.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LaneStatus {
    /// The car reached the flag (this step or before).
    pub terminated: bool,
    /// The episode hit its step limit (this step or before).
    pub truncated: bool,
}

impl LaneStatus {
    /// True when the lane's episode is over for either reason.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// `n` independent MountainCar episodes under one configuration.
#[derive(Clone, Debug)]
pub struct MountainCarBatch {
    config: MountainCarConfig,
    states: Vec<MountainCarState>,
    elapsed_steps: Vec<u32>,
    status: Vec<LaneStatus>,
    /// Each lane's `cos(3 * position)` for the step in progress.
    cos_scratch: Vec<f64>,
}

impl MountainCarBatch {
    /// `lanes` cars under `config`, each reset with seed = its lane index.
    pub fn new(config: MountainCarConfig, lanes: usize) -> Result<Self, EnvError> {
        config.validate()?;
        let mut batch = Self {
            config,
            states: vec![
                MountainCarState {
                    position: 0.0,
                    velocity: 0.0,
                };
                lanes
            ],
            elapsed_steps: vec![0; lanes],
            status: vec![LaneStatus::default(); lanes],
            cos_scratch: vec![0.0; lanes],
        };
        for lane in 0..lanes {
            batch.reset_lane(lane, lane as u64);
        }
        Ok(batch)
    }

    /// Number of lanes.
    pub fn lanes(&self) -> usize {
        self.states.len()
    }

    /// Starts lane `lane` afresh where Gymnasium's `reset(seed=seed)` starts.
    ///
    /// # Panics
    /// If `lane` is out of range.
    pub fn reset_lane(&mut self, lane: usize, seed: u64) {
        self.states[lane] = MountainCarState {
            position: start_position(&self.config, seed),
            velocity: 0.0,
        };
        self.elapsed_steps[lane] = 0;
        self.status[lane] = LaneStatus::default();
    }

    /// Every lane's state (position, velocity), in lane order.
    pub fn states(&self) -> &[MountainCarState] {
        &self.states
    }

    /// Every lane's episode status after the last step.
    pub fn status(&self) -> &[LaneStatus] {
        &self.status
    }

    /// Steps every running lane with its action (`actions[lane]`, 0 left, 1 none, 2 right);
    /// lanes already done are left as they are.
    ///
    /// # Panics
    /// If `actions` has another length than the batch or holds an action above 2.
    #[inline]
    pub fn step(&mut self, actions: &[usize]) {
        assert_eq!(actions.len(), self.lanes(), "one action per lane");
        // Two passes: first every lane's cos(3 * position), a loop of nothing but libm calls
        // that the CPU overlaps; then the rest of the step, cheap arithmetic.
        for (cos_3x, state) in self.cos_scratch.iter_mut().zip(&self.states) {
            *cos_3x = (3.0 * state.position).cos();
        }
        let limit = self.config.max_episode_steps;
        for ((((state, elapsed), status), &action), &cos_3x) in self
            .states
            .iter_mut()
            .zip(&mut self.elapsed_steps)
            .zip(&mut self.status)
            .zip(actions)
            .zip(&self.cos_scratch)
        {
            assert!(action < 3, "MountainCar action {action} out of range");
            if status.done() {
                continue;
            }
            let (next, terminated) = state.next_given_cos(action, cos_3x);
            *state = next;
            *elapsed += 1;
            *status = LaneStatus {
                terminated,
                truncated: *elapsed >= limit,
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Environment, MountainCar};

    /// Each lane against its own single environment, bit for bit, over episodes that end by
    /// the flag and by the step limit, with the lanes on different action patterns.
    #[test]
    fn lanes_are_the_single_environment_bit_for_bit() {
        let lanes = 5;
        let mut batch = MountainCarBatch::new(MountainCarConfig::default(), lanes).unwrap();
        let mut singles: Vec<MountainCar> = (0..lanes)
            .map(|lane| {
                let mut env = MountainCar::default();
                env.reset(lane as u64, None).unwrap();
                env
            })
            .collect();
        // Lane 0 pushes along the velocity (reaches the flag), the others follow patterns.
        let mut ended = vec![false; lanes];
        let mut steps = 0;
        while !ended.iter().all(|&e| e) {
            let actions: Vec<usize> = (0..lanes)
                .map(|lane| match lane {
                    0 => {
                        if batch.states()[0].velocity >= 0.0 {
                            2
                        } else {
                            0
                        }
                    }
                    _ => (steps / (lane * 7)) % 3,
                })
                .collect();
            batch.step(&actions);
            for lane in 0..lanes {
                if ended[lane] {
                    continue;
                }
                let single = singles[lane].step(actions[lane]).unwrap();
                let state = batch.states()[lane];
                assert_eq!(state.position, single.observation[0], "lane {lane}");
                assert_eq!(state.velocity, single.observation[1], "lane {lane}");
                let status = batch.status()[lane];
                assert_eq!(status.terminated, single.terminated, "lane {lane}");
                assert_eq!(status.truncated, single.truncated, "lane {lane}");
                ended[lane] = single.done();
            }
            steps += 1;
        }
        assert!(
            batch.status()[0].terminated,
            "the velocity rule reaches the flag"
        );
        assert!(batch.status().iter().any(|s| s.truncated && !s.terminated));
        // Done lanes stay put until they are reset.
        let frozen = batch.states().to_vec();
        batch.step(&vec![2; lanes]);
        assert_eq!(batch.states(), frozen.as_slice());
        batch.reset_lane(3, 42);
        let mut env = MountainCar::default();
        let start = env.reset(42, None).unwrap();
        assert_eq!(batch.states()[3].position, start[0]);
        assert!(!batch.status()[3].done());
    }
}
