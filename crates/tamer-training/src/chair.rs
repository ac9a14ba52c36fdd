//! Seating someone in front of a training block on a virtual clock.
//!
//! A [`Chair`] is what the participant faces: a bare [`TrainingLoop`] (the simulator) or a
//! whole study session in a training stage (a headless script). An [`Occupant`] watches
//! the steps it is shown and answers with timed inputs. [`sit`] runs the two together
//! until the block ends, visiting every moment at which either acts, in time order, so a
//! reaction to a step can arrive before the next step however short the reaction delay
//! is. Both callers go through this one function; it is what makes a simulated seed the
//! study's block with a simulated person in the chair.

use crate::training_loop::{Micros, ShownStep, TrainingLoop, seconds};
use crate::{BlockInput, TrainingError};

/// What an occupant faces.
pub trait Chair {
    /// What can go wrong.
    type Error: From<TrainingError>;
    /// The earliest block time at which the block acts by itself (`None`: it waits for
    /// an input, or has ended).
    fn next_wakeup(&self) -> Option<Micros>;
    /// Lets block time run to `at`.
    fn advance(&mut self, at: Micros) -> Result<(), Self::Error>;
    /// Applies an input at block time `at`.
    fn input(&mut self, at: Micros, input: BlockInput) -> Result<(), Self::Error>;
    /// The steps shown since the last call.
    fn take_shown_steps(&mut self) -> Vec<ShownStep>;
    /// Whether the block is still running.
    fn in_block(&self) -> bool;
}

/// Whoever sits in the chair.
pub trait Occupant {
    /// What can go wrong.
    type Error;
    /// When its next input is due (`None`: nothing planned).
    fn next_at(&self) -> Option<Micros>;
    /// Sees steps as they are shown; may plan inputs at or after their times.
    fn watch(&mut self, shown: &[ShownStep]) -> Result<(), Self::Error>;
    /// Its next input due at or before `at`, if any.
    fn pop_due(&mut self, at: Micros) -> Result<Option<BlockInput>, Self::Error>;
}

/// Runs `occupant` in front of `chair` from the block's start until the block ends.
pub fn sit<C, O>(chair: &mut C, occupant: &mut O) -> Result<(), C::Error>
where
    C: Chair,
    O: Occupant,
    C::Error: From<O::Error>,
{
    // The first step is shown at block time 0; a caller may have taken it already.
    let mut now = 0;
    let mut first = true;
    while chair.in_block() {
        if !std::mem::take(&mut first) {
            now = match (chair.next_wakeup(), occupant.next_at()) {
                (Some(a), Some(b)) => a.min(b),
                (a, b) => a.or(b).ok_or(TrainingError::Stalled { at: seconds(now) })?,
            };
        }
        chair.advance(now)?;
        occupant.watch(&chair.take_shown_steps())?;
        while chair.in_block() {
            let Some(input) = occupant.pop_due(now)? else {
                break;
            };
            chair.input(now, input)?;
            occupant.watch(&chair.take_shown_steps())?;
        }
    }
    Ok(())
}

impl Chair for TrainingLoop {
    type Error = TrainingError;

    fn next_wakeup(&self) -> Option<Micros> {
        TrainingLoop::next_wakeup(self)
    }

    fn advance(&mut self, at: Micros) -> Result<(), TrainingError> {
        TrainingLoop::advance(self, self.caller_time(at)).map(drop)
    }

    fn input(&mut self, at: Micros, input: BlockInput) -> Result<(), TrainingError> {
        let now = self.caller_time(at);
        // As the study engine does: time catches up before the input applies.
        if TrainingLoop::advance(self, now)?.is_none() {
            self.apply(now, input)?;
        }
        Ok(())
    }

    fn take_shown_steps(&mut self) -> Vec<ShownStep> {
        TrainingLoop::take_shown_steps(self)
    }

    fn in_block(&self) -> bool {
        self.ended().is_none()
    }
}
