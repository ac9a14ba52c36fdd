//! Owned copies of what the engine says to show, so the worker thread can hand a frame's
//! worth of state to the render thread without either waiting for the other.
//!
//! Why a mirror at all: the engine's [`View`] and [`Screen`] borrow from the [`Session`]
//! (texts, the instrument, the problems string), and the session lives on the worker thread,
//! which mutates it between frames. The render thread cannot hold those borrows, so each
//! published state carries this owned copy; its fields are the engine's own types
//! ([`Block`], [`Status`], [`Outcome`], [`Snapshot`]) wherever those are owned already.
//!
//! [`Session`]: tamer_study::Session

use std::collections::BTreeMap;
use std::sync::Arc;
use tamer_env::Snapshot;
use tamer_learner::Condition;
use tamer_questionnaires::Instrument;
use tamer_study::{Block, Outcome, Screen, Status, View};

/// An owned [`Screen`].
#[derive(Clone, Debug)]
pub enum ScreenView {
    /// Welcome and consent.
    Welcome {
        /// The text.
        text: String,
    },
    /// A form to fill in.
    Questionnaire {
        /// The instrument (shared: the same form is published many times).
        instrument: Arc<Instrument>,
        /// The order to show its items in (indices into its items).
        item_order: Vec<usize>,
        /// The condition just finished.
        condition: Option<Condition>,
        /// Why the last submission was refused.
        problems: Option<String>,
    },
    /// Text before a block.
    Instructions {
        /// The block.
        block: Block,
        /// The text.
        text: String,
    },
    /// Training with `block`'s feedback channel.
    Training {
        /// The block.
        block: Block,
    },
    /// The last screen.
    Debrief {
        /// The text.
        text: String,
    },
    /// Nothing more to do.
    Ended(Outcome),
}

/// An owned [`View`].
#[derive(Clone, Debug)]
pub struct SessionView {
    /// The current screen.
    pub screen: ScreenView,
    /// Current stage index and stage count.
    pub stage: (usize, usize),
    /// Whether and why the agent is halted.
    pub status: Status,
    /// What to draw, while training.
    pub snapshot: Option<Snapshot>,
    /// The last utterance's transcript and score.
    pub last_utterance: Option<(String, f64)>,
    /// The action the last utterance advised, and whether its score counted too.
    pub last_advice: Option<(String, bool)>,
    /// Completed episodes and the episode budget.
    pub episodes: Option<(u32, Option<u32>)>,
    /// Seconds of training left.
    pub time_left: Option<f64>,
    /// The reaction delay measured in practice.
    pub reaction_delay: Option<f64>,
}

impl SessionView {
    /// Copies `view`; instruments are shared through `instruments` (keyed by id) so a form is
    /// cloned once per session, not once per frame.
    pub fn copy(view: &View<'_>, instruments: &mut BTreeMap<String, Arc<Instrument>>) -> Self {
        let screen = match &view.screen {
            Screen::Welcome { text } => ScreenView::Welcome {
                text: (*text).to_owned(),
            },
            Screen::Questionnaire {
                instrument,
                item_order,
                condition,
                problems,
            } => ScreenView::Questionnaire {
                instrument: instruments
                    .entry(instrument.id.clone())
                    .or_insert_with(|| Arc::new((*instrument).clone()))
                    .clone(),
                item_order: item_order.clone(),
                condition: *condition,
                problems: problems.map(str::to_owned),
            },
            Screen::Instructions { block, text } => ScreenView::Instructions {
                block: *block,
                text: text.clone(),
            },
            Screen::Training { block } => ScreenView::Training { block: *block },
            Screen::Debrief { text } => ScreenView::Debrief {
                text: (*text).to_owned(),
            },
            Screen::Ended(outcome) => ScreenView::Ended(*outcome),
        };
        Self {
            screen,
            stage: view.stage,
            status: view.status,
            snapshot: view.snapshot.clone(),
            last_utterance: view.last_utterance.map(|(t, s)| (t.to_owned(), s)),
            last_advice: view.last_advice.map(|(a, j)| (a.to_owned(), j)),
            episodes: view.episodes,
            time_left: view.time_left,
            reaction_delay: view.reaction_delay,
        }
    }
}
