//! The experimenter's figures, folded from the session log's records one at a time: the
//! same fold runs live (the worker feeds it the lines it tails) and in the replay viewer
//! (fed the records up to the scrubbed time), so both show what the log says.
//!
//! The one figure the log cannot give is the teacher's consistency: whether each verdict
//! agreed with H's prediction before the update. The worker reads that prediction from the
//! learner just before it applies the feedback and hands it in with
//! [`SessionStats::add_prediction`]; a replay has none and shows the figure as unknown.

use tamer_learner::Condition;
use tamer_study::{Event, FeedbackSource, Record};
use tamer_training::HaltReason;

/// One feedback event as a mark on the timeline.
#[derive(Clone, Debug, PartialEq)]
pub struct FeedbackMark {
    /// When it reached the learner, session seconds.
    pub time: f64,
    /// h in [-2, 2].
    pub value: f64,
    /// Key or speech.
    pub source: FeedbackSource,
    /// What was said, for speech.
    pub transcript: Option<String>,
    /// H's prediction for the pair on screen at the feedback's time, before the update
    /// (live sessions only).
    pub prediction: Option<f64>,
}

impl FeedbackMark {
    /// Whether the verdict agreed in sign with H's prediction (`None` without one).
    pub fn agrees(&self) -> Option<bool> {
        self.prediction.map(|p| p * self.value > 0.0)
    }
}

/// One training block (practice or a condition) as the log tells it.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockStats {
    /// The stage's name in the log, e.g. `practice` or `training nlp`.
    pub name: String,
    /// The condition (`None` for practice).
    pub condition: Option<Condition>,
    /// Session time the block started.
    pub started: f64,
    /// Session time it ended, once it has.
    pub ended: Option<f64>,
    /// Each completed episode's return, in order.
    pub returns: Vec<f64>,
    /// The greedy evaluation's mean return, once it ran.
    pub evaluation: Option<f64>,
    /// The block's feedback, in order.
    pub feedback: Vec<FeedbackMark>,
    /// Halts by reason: key pauses, speaking halts, experimenter pauses.
    pub halts: HaltCounts,
}

/// How often the agent halted, and for how long.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HaltCounts {
    /// Halts after a key press (Deep TAMER with pauses).
    pub key: u32,
    /// Halts while the participant spoke (language with pauses).
    pub speaking: u32,
    /// Experimenter pauses.
    pub experimenter: u32,
    /// Seconds halted, counting halts that have ended.
    pub seconds: f64,
    /// Of those, seconds paused by the experimenter (they do not count as training time).
    pub experimenter_seconds: f64,
}

impl BlockStats {
    /// Feedback events per minute of the block so far (as of session time `now`).
    pub fn feedback_per_minute(&self, now: f64) -> f64 {
        let minutes = (self.ended.unwrap_or(now) - self.started) / 60.0;
        if minutes > 0.0 {
            self.feedback.len() as f64 / minutes
        } else {
            0.0
        }
    }

    /// Positive and negative feedback events.
    pub fn balance(&self) -> (usize, usize) {
        let positive = self.feedback.iter().filter(|f| f.value > 0.0).count();
        let negative = self.feedback.iter().filter(|f| f.value < 0.0).count();
        (positive, negative)
    }

    /// Verdicts that agreed with H's prediction, out of those with a prediction, over
    /// the last `window` events with one.
    pub fn consistency(&self, window: usize) -> (usize, usize) {
        let judged: Vec<bool> = self
            .feedback
            .iter()
            .filter_map(FeedbackMark::agrees)
            .collect();
        let recent = &judged[judged.len().saturating_sub(window)..];
        (recent.iter().filter(|a| **a).count(), recent.len())
    }
}

/// The last utterance that was scored.
#[derive(Clone, Debug, PartialEq)]
pub struct LastUtterance {
    /// What was heard.
    pub transcript: String,
    /// The score as produced.
    pub score: f64,
    /// Seconds from the end of speech to the score reaching the session.
    pub latency: f64,
}

/// The reaction delay fitted at the end of practice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReactionFit {
    /// Seconds (`None`: too little practice feedback to fit).
    pub delay: Option<f64>,
    /// Correlation of feedback and the oracle's verdicts at that delay.
    pub correlation: Option<f64>,
    /// Practice feedback events it was fitted from.
    pub events: usize,
}

/// Everything the dashboard shows that comes from the log.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SessionStats {
    /// Training blocks in the order they started (a resumed block continues its entry).
    pub blocks: Vec<BlockStats>,
    /// Utterances heard (scored or discarded).
    pub heard: usize,
    /// Utterances transcribed and scored.
    pub scored: usize,
    /// The last scored utterance.
    pub last_utterance: Option<LastUtterance>,
    /// The practice fit.
    pub reaction: Option<ReactionFit>,
    /// The halt in force: its reason and when it began.
    pub halted: Option<(HaltReason, f64)>,
    /// Whether the next feedback record belongs to a block that is running.
    in_block: bool,
}

impl SessionStats {
    /// The figures of a whole list of records.
    pub fn from_records<'a>(records: impl IntoIterator<Item = &'a Record>) -> Self {
        let mut stats = Self::default();
        for r in records {
            stats.add(r);
        }
        stats
    }

    /// Folds in one record.
    pub fn add(&mut self, record: &Record) {
        let time = record.time;
        match &record.event {
            Event::StageStarted { name, .. } => {
                self.in_block = false;
                self.halted = None;
                let training = name == "practice" || name.starts_with("training ");
                if training {
                    self.in_block = true;
                    // A resumed block continues where its entry left off.
                    if self.blocks.last().is_none_or(|b| &b.name != name) {
                        self.blocks.push(BlockStats {
                            name: name.clone(),
                            condition: None,
                            started: time,
                            ended: None,
                            returns: Vec::new(),
                            evaluation: None,
                            feedback: Vec::new(),
                            halts: HaltCounts::default(),
                        });
                    }
                }
            }
            Event::EpisodeEnded {
                condition,
                episode,
                episode_return,
                ..
            } => {
                if let Some(b) = self.current() {
                    b.condition = *condition;
                    // A resumed block replays from its last completed episode.
                    b.returns.truncate(*episode as usize);
                    b.returns.push(*episode_return);
                }
            }
            Event::Feedback {
                source,
                value,
                transcript,
                condition,
                ..
            } => {
                if let Some(b) = self.current() {
                    b.condition = *condition;
                    b.feedback.push(FeedbackMark {
                        time,
                        value: *value,
                        source: *source,
                        transcript: transcript.clone(),
                        prediction: None,
                    });
                }
            }
            Event::Halted { reason, .. } => {
                self.halted = Some((*reason, time));
                if let Some(b) = self.current() {
                    match reason {
                        HaltReason::KeyPause => b.halts.key += 1,
                        HaltReason::Speaking => b.halts.speaking += 1,
                        HaltReason::Experimenter => b.halts.experimenter += 1,
                    }
                }
            }
            Event::Continued { .. } => {
                if let Some((reason, since)) = self.halted.take()
                    && let Some(b) = self.current()
                {
                    b.halts.seconds += time - since;
                    if reason == HaltReason::Experimenter {
                        b.halts.experimenter_seconds += time - since;
                    }
                }
            }
            Event::TrainingEnded { condition, .. } => {
                if let Some(b) = self.current() {
                    b.condition = *condition;
                    b.ended = Some(time);
                }
                self.halted = None;
            }
            Event::Evaluation {
                condition,
                mean_return,
                ..
            } => {
                if let Some(b) = self.blocks.last_mut() {
                    b.condition = Some(*condition);
                    b.evaluation = Some(*mean_return);
                }
                self.in_block = false;
            }
            Event::UtteranceScored {
                transcript,
                score,
                end,
                ..
            } => {
                self.heard += 1;
                self.scored += 1;
                self.last_utterance = Some(LastUtterance {
                    transcript: transcript.clone(),
                    score: *score,
                    latency: time - end,
                });
            }
            Event::UtteranceDiscarded { .. } => self.heard += 1,
            Event::ReactionDelayFitted {
                delay,
                correlation,
                events,
            } => {
                self.reaction = Some(ReactionFit {
                    delay: *delay,
                    correlation: *correlation,
                    events: *events,
                });
            }
            Event::SessionResumed { .. } => {
                self.in_block = false;
                self.halted = None;
            }
            _ => {}
        }
    }

    /// Attaches H's prediction to the last feedback mark (see the module doc).
    pub fn add_prediction(&mut self, prediction: f64) {
        if let Some(mark) = self.blocks.last_mut().and_then(|b| b.feedback.last_mut()) {
            mark.prediction = Some(prediction);
        }
    }

    /// The block in progress, or the last one.
    pub fn latest(&self) -> Option<&BlockStats> {
        self.blocks.last()
    }

    fn current(&mut self) -> Option<&mut BlockStats> {
        if self.in_block {
            self.blocks.last_mut()
        } else {
            None
        }
    }
}
