//! Every seed a run uses, derived in one place, so that a simulated seed and a study
//! participant with the same number start from exactly the same randomness.
//!
//! A *run* is one participant of a protocol (the study) or one seed (the simulator):
//! [`RunSeeds::new`] mixes the protocol's seed with the participant number. Each training
//! block of the run (practice, or one condition) gets its own stream from the block's
//! name, not its position, so a condition trains the same whatever the condition order.
//! Evaluation starts are the same for every run and condition, so conditions are compared
//! on the same episodes.

use crate::Block;

/// Seeds of the evaluation episodes start here: disjoint from the training episodes'.
const EVALUATION_SEED_BASE: u64 = 1_000_000_000;

/// Mixes seeds (splitmix64's finaliser over each part) so nearby inputs give unrelated
/// seeds.
pub fn mix(parts: &[u64]) -> u64 {
    parts.iter().fold(0x9E37_79B9_7F4A_7C15u64, |acc, &p| {
        let mut z = acc ^ p.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    })
}

/// The seeds of one run: a participant of a protocol, or one simulated seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunSeeds {
    run: u64,
}

impl RunSeeds {
    /// The run of participant (or simulated seed) `participant` under a protocol seeded
    /// with `protocol_seed`.
    pub fn new(protocol_seed: u64, participant: u64) -> Self {
        Self {
            run: mix(&[protocol_seed, participant]),
        }
    }

    /// The seeds of one training block of the run.
    pub fn block(self, block: Block) -> BlockSeeds {
        let tag = match block {
            Block::Practice(_) => 0,
            Block::Condition(c) => 1 + c as u64,
        };
        BlockSeeds {
            block: mix(&[self.run, tag]),
        }
    }
}

/// The seeds of one training block.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BlockSeeds {
    block: u64,
}

impl BlockSeeds {
    /// The learner's weights, exploration and replay draws.
    pub fn learner(self) -> u64 {
        mix(&[self.block, 1])
    }

    /// The start of training episode `episode` (0-based).
    pub fn episode(self, episode: u32) -> u64 {
        mix(&[self.block, 2, u64::from(episode)])
    }

    /// A simulated teacher's randomness; `extra` is the script's own teacher seed.
    pub fn teacher(self, extra: u64) -> u64 {
        mix(&[self.block, 3, extra])
    }
}

/// The start of evaluation episode `run` (0-based): the same for every run and condition.
pub fn evaluation_episode(run: u32) -> u64 {
    EVALUATION_SEED_BASE + u64::from(run)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tamer_learner::Condition;

    #[test]
    fn blocks_get_distinct_streams_that_do_not_depend_on_the_order() {
        let run = RunSeeds::new(2021, 7);
        let practice = run.block(Block::Practice(Condition::DeepTamer));
        let nlp = run.block(Block::Condition(Condition::Nlp));
        assert_ne!(practice, nlp);
        // The practice block's stream does not depend on which condition it practises.
        assert_eq!(practice, run.block(Block::Practice(Condition::Nlp)));
        assert_eq!(
            nlp,
            RunSeeds::new(2021, 7).block(Block::Condition(Condition::Nlp))
        );
        assert_ne!(
            nlp,
            RunSeeds::new(2021, 8).block(Block::Condition(Condition::Nlp))
        );
        let streams = [
            nlp.learner(),
            nlp.episode(0),
            nlp.episode(1),
            nlp.teacher(0),
        ];
        for (i, a) in streams.iter().enumerate() {
            for b in &streams[i + 1..] {
                assert_ne!(a, b);
            }
        }
    }

    #[test]
    fn evaluation_starts_are_fixed_and_apart_from_training() {
        assert_eq!(evaluation_episode(0), 1_000_000_000);
        assert_eq!(evaluation_episode(19), 1_000_000_019);
    }

    #[test]
    fn mix_is_splitmix_over_the_parts() {
        // One part: splitmix64's output for state 0 after one increment.
        assert_eq!(mix(&[0]), {
            let mut z = 0x9E37_79B9_7F4A_7C15u64 ^ 0x9E37_79B9_7F4A_7C15;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        });
        assert_ne!(mix(&[1, 2]), mix(&[2, 1]));
    }
}
