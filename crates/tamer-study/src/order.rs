//! Condition orders: who trains which condition when.
//!
//! The paper says only that "the order that these variants were presented were randomly
//! chosen". Three policies are offered: a balanced Latin square by participant number
//! (Williams 1949; first-order carry-over balanced, the usual choice for a within-subjects
//! factor), a random order per participant seeded from the protocol seed and the
//! participant number (the paper's literal reading), and a fixed list (pilots, demos).

use crate::StudyError;
use crate::protocol::Protocol;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tamer_learner::Condition;

/// How a participant's condition order is chosen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "policy", rename_all = "kebab-case", deny_unknown_fields)]
pub enum OrderPolicy {
    /// Everyone gets the protocol's `conditions` in the listed order (or `order`, if given).
    Fixed {
        /// The order; absent means the `conditions` list order.
        #[serde(default)]
        order: Option<Vec<Condition>>,
    },
    /// A uniformly random permutation per participant, seeded by the protocol seed, this
    /// `seed` and the participant number, so a plan is reproducible.
    SeededRandom {
        /// Mixed into the protocol seed.
        #[serde(default)]
        seed: u64,
    },
    /// Williams' balanced Latin square over the `conditions` list: participant `k` (1-based)
    /// gets row `(k - 1) mod rows` (rows = n for an even number of conditions, 2n for odd).
    /// A struct variant without fields, not a unit one: serde ignores the other fields of
    /// an internally tagged unit variant, so `deny_unknown_fields` would not refuse a
    /// misspelt setting beside `"policy": "latin-square"`.
    LatinSquare {},
}

impl OrderPolicy {
    pub(crate) fn validate(&self, protocol: &Protocol) -> Result<(), StudyError> {
        let OrderPolicy::Fixed { order: Some(order) } = self else {
            return Ok(());
        };
        let listed: Vec<Condition> = protocol.conditions.iter().map(|c| c.condition).collect();
        let mut sorted = order.clone();
        sorted.sort_by_key(|c| c.id());
        let mut want = listed.clone();
        want.sort_by_key(|c| c.id());
        if sorted != want {
            return Err(StudyError::InvalidProtocol {
                file: protocol.source.display().to_string(),
                field: "order.order".into(),
                allowed: format!(
                    "each of the protocol's conditions exactly once: {}",
                    listed.iter().map(|c| c.id()).collect::<Vec<_>>().join(", ")
                ),
            });
        }
        Ok(())
    }

    /// The order for participant number `participant` (1-based) over `conditions`.
    pub fn order_for(
        &self,
        conditions: &[Condition],
        seed: u64,
        participant: u32,
    ) -> Vec<Condition> {
        match self {
            OrderPolicy::Fixed { order } => order.clone().unwrap_or_else(|| conditions.to_vec()),
            OrderPolicy::SeededRandom { seed: extra } => {
                let mixed = seed
                    ^ extra.rotate_left(17)
                    ^ u64::from(participant).wrapping_mul(0x9E37_79B9_7F4A_7C15);
                let mut rng = ChaCha8Rng::seed_from_u64(mixed);
                let mut order = conditions.to_vec();
                order.shuffle(&mut rng);
                order
            }
            OrderPolicy::LatinSquare {} => {
                let rows = williams_square(conditions.len());
                let row = &rows[(participant.saturating_sub(1) as usize) % rows.len()];
                row.iter().map(|&i| conditions[i]).collect()
            }
        }
    }
}

/// Williams' balanced Latin square for `n` treatments, as rows of treatment indices.
///
/// The first row is 0, 1, n-1, 2, n-2, ...; row `r` adds `r` to each entry (mod n). For even
/// n these n rows put every treatment in every position once and let every treatment follow
/// every other exactly once. For odd n the mirrored rows are appended (2n rows), which
/// restores the carry-over balance. For n = 4: 0 1 3 2 / 1 2 0 3 / 2 3 1 0 / 3 0 2 1.
pub fn williams_square(n: usize) -> Vec<Vec<usize>> {
    if n == 0 {
        return vec![Vec::new()];
    }
    let mut first = Vec::with_capacity(n);
    let (mut lo, mut hi) = (0usize, n);
    for j in 0..n {
        if j == 0 || j % 2 == 1 {
            first.push(lo);
            lo += 1;
        } else {
            hi -= 1;
            first.push(hi);
        }
    }
    let mut rows: Vec<Vec<usize>> = (0..n)
        .map(|r| first.iter().map(|&v| (v + r) % n).collect())
        .collect();
    if n % 2 == 1 {
        let mirrored: Vec<Vec<usize>> = rows
            .iter()
            .map(|row| row.iter().rev().copied().collect())
            .collect();
        rows.extend(mirrored);
    }
    rows
}

/// One participant's place in the plan.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlanRow {
    /// The participant id, `P01`, `P02`, ...
    pub participant: String,
    /// The participant number the order derives from.
    pub number: u32,
    /// The condition order.
    pub order: Vec<Condition>,
}

/// The standard participant id for a number: `P01` .. `P99`, `P100`, ...
pub fn participant_id(number: u32) -> String {
    format!("P{number:02}")
}

/// The participant number in an id: its trailing digits (`P07` -> 7, `pilot-12` -> 12).
pub fn participant_number(id: &str) -> Result<u32, StudyError> {
    let valid_chars = !id.is_empty()
        && id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    let digits: String = id
        .chars()
        .rev()
        .take_while(char::is_ascii_digit)
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    match digits.parse::<u32>() {
        Ok(n) if valid_chars && n > 0 => Ok(n),
        _ => Err(StudyError::BadParticipant { id: id.to_owned() }),
    }
}

impl Protocol {
    /// The condition order of one participant.
    pub fn order_for(&self, participant: u32) -> Vec<Condition> {
        let conditions: Vec<Condition> = self.conditions.iter().map(|c| c.condition).collect();
        self.order.order_for(&conditions, self.seed, participant)
    }

    /// The orders of participants 1..=n.
    pub fn plan(&self, participants: u32) -> Vec<PlanRow> {
        (1..=participants)
            .map(|number| PlanRow {
                participant: participant_id(number),
                number,
                order: self.order_for(number),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn williams_four_is_the_textbook_square() {
        assert_eq!(
            williams_square(4),
            vec![
                vec![0, 1, 3, 2],
                vec![1, 2, 0, 3],
                vec![2, 3, 1, 0],
                vec![3, 0, 2, 1]
            ]
        );
    }

    #[test]
    fn williams_odd_is_carry_over_balanced_over_2n_rows() {
        let rows = williams_square(3);
        assert_eq!(rows.len(), 6);
        let mut follows = [[0u32; 3]; 3];
        for row in &rows {
            for w in row.windows(2) {
                follows[w[0]][w[1]] += 1;
            }
        }
        for (a, row) in follows.iter().enumerate() {
            for (b, &n) in row.iter().enumerate() {
                assert_eq!(n, u32::from(a != b) * 2, "{a} -> {b}");
            }
        }
    }

    #[test]
    fn participant_numbers_come_from_trailing_digits() {
        assert_eq!(participant_number("P07").unwrap(), 7);
        assert_eq!(participant_number("pilot-12").unwrap(), 12);
        assert!(participant_number("P").is_err());
        assert!(participant_number("P00").is_err());
        assert!(participant_number("../P1").is_err());
        assert_eq!(participant_id(3), "P03");
    }
}
