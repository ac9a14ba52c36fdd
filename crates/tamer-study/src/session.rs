//! The session state machine: plain state ([`Session`]) advanced by [`step`] with one
//! [`Input`] and the caller's [`Clock`], after rapier's pipeline idiom.
//!
//! A session is a list of [`Stage`]s: welcome and consent, the pre-questionnaires, practice
//! instructions and practice, then per condition its instructions, training (ending in the
//! evaluation) and the post-condition questionnaires, then the debrief. The engine alone
//! decides when the environment steps: at `step_rate_hz` on the clock, catching up on
//! every input, never inside a pause. Pauses are exact on the clock: Deep TAMER with pauses
//! halts from the key press for `key_pause_seconds`; language with pauses halts from the
//! moment the engine learns of the speech onset until the utterance is scored (steps the
//! agent took before the onset event arrived are not undone). Every event is logged.

use crate::clock::Clock;
use crate::markers::{MarkerSink, MarkerStream};
use crate::protocol::{PracticeUnit, Protocol};
use crate::provenance::{Build, Provenance};
use crate::record::{Durability, Event, FeedbackSource, Record, SessionLog, log_path};
use crate::recordings::Recording;
use crate::{StudyError, participant_number};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use tamer_env::Snapshot;
use tamer_learner::{AdviceEvent, Condition, FeedbackEvent};
use tamer_questionnaires::{Answers, Instrument, QuestionnaireError};
use tamer_training::{
    Applied, BlockInput, BlockSetup, Budget, EndReason, Halt, LoopEvent, RestoredInput,
    TrainingLoop, seeds::RunSeeds,
};
pub use tamer_training::{Block, ExperimenterCommand, ShownStep, UtteranceEvent};

/// One input to [`step`].
#[derive(Clone, Debug, PartialEq)]
pub enum Input {
    /// Time advanced; nothing else happened.
    Tick,
    /// The participant pressed "continue" on a text screen.
    Continue,
    /// The participant's consent decision on the welcome screen.
    Consent(bool),
    /// A submitted questionnaire form.
    Answers(Answers),
    /// A key press, by key name.
    Key(String),
    /// The speech pipeline's report.
    Utterance(UtteranceEvent),
    /// The speech pipeline's report on an utterance, with what the microphone heard of it:
    /// the session keeps the audio beside the log when the protocol says so
    /// ([`crate::recordings`]).
    Recorded(UtteranceEvent, Recording),
    /// An experimenter command.
    Experimenter(ExperimenterCommand),
}

/// One step of the session.
#[derive(Clone, Debug, PartialEq)]
pub enum Stage {
    /// Welcome and consent.
    Welcome,
    /// A questionnaire, after a condition or not.
    Questionnaire {
        /// Instrument id.
        instrument: String,
        /// The condition just finished.
        condition: Option<Condition>,
    },
    /// Instructions before a block.
    Instructions(Block),
    /// Training (and, for a condition, its evaluation).
    Training(Block),
    /// The last screen.
    Debrief,
}

impl Stage {
    /// A short name for logs.
    pub fn name(&self) -> String {
        match self {
            Stage::Welcome => "welcome".into(),
            Stage::Questionnaire {
                instrument,
                condition,
            } => match condition {
                Some(c) => format!("questionnaire {instrument} after {c}"),
                None => format!("questionnaire {instrument}"),
            },
            Stage::Instructions(Block::Practice(_)) => "instructions practice".into(),
            Stage::Instructions(Block::Condition(c)) => format!("instructions {c}"),
            Stage::Training(Block::Practice(_)) => "practice".into(),
            Stage::Training(Block::Condition(c)) => format!("training {c}"),
            Stage::Debrief => "debrief".into(),
        }
    }
}

/// Builds the stage list for a protocol and a condition order.
pub fn stages(protocol: &Protocol, order: &[Condition]) -> Vec<Stage> {
    let q = &protocol.questionnaires;
    let form = |id: &String, condition| Stage::Questionnaire {
        instrument: id.clone(),
        condition,
    };
    let mut out = vec![Stage::Welcome];
    out.extend(q.pre.iter().map(|id| form(id, None)));
    if protocol.practice.iterations > 0 {
        let block = Block::Practice(protocol.practice.condition);
        out.extend([Stage::Instructions(block), Stage::Training(block)]);
    }
    for &c in order {
        out.extend([
            Stage::Instructions(Block::Condition(c)),
            Stage::Training(Block::Condition(c)),
        ]);
        out.extend(q.post_condition.iter().map(|id| form(id, Some(c))));
    }
    out.extend(q.post_study.iter().map(|id| form(id, None)));
    out.push(Stage::Debrief);
    out
}

/// Why the simulation is halted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Status {
    /// The agent acts at the step rate.
    Running,
    /// Deep TAMER with pauses: halted after a key until `until`.
    PausedAfterKey {
        /// When stepping resumes.
        until: f64,
    },
    /// Language with pauses: halted since the speech onset, until the utterance is scored.
    PausedWhileSpeaking {
        /// The onset.
        since: f64,
    },
    /// The experimenter paused the session.
    PausedByExperimenter,
    /// No training on this screen.
    NotTraining,
}

/// How the session ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Through the debrief.
    Finished,
    /// Consent was declined.
    ConsentDeclined,
    /// The experimenter aborted.
    Aborted,
}

/// What a screen shows.
#[derive(Clone, Debug)]
pub enum Screen<'a> {
    /// Welcome and consent.
    Welcome {
        /// The text.
        text: &'a str,
    },
    /// A form to fill in.
    Questionnaire {
        /// The instrument.
        instrument: &'a Instrument,
        /// The order to show its items in, as indices into `instrument.items`.
        item_order: Vec<usize>,
        /// The condition just finished.
        condition: Option<Condition>,
        /// Why the last submission was refused, if it was.
        problems: Option<&'a str>,
    },
    /// Text before a block.
    Instructions {
        /// The block.
        block: Block,
        /// The text.
        text: String,
    },
    /// The agent acting, with the feedback channel of `block`'s condition.
    Training {
        /// The block.
        block: Block,
    },
    /// The last screen.
    Debrief {
        /// The text.
        text: &'a str,
    },
    /// Nothing more to do.
    Ended(Outcome),
}

/// A read-only view of what to show; the GUI decides nothing.
#[derive(Clone, Debug)]
pub struct View<'a> {
    /// The current screen.
    pub screen: Screen<'a>,
    /// Index of the current stage and the number of stages (a progress bar).
    pub stage: (usize, usize),
    /// Whether and why the agent is halted.
    pub status: Status,
    /// What to draw of the environment, while training.
    pub snapshot: Option<Snapshot>,
    /// The last utterance's transcript and score.
    pub last_utterance: Option<(&'a str, f64)>,
    /// The action the last utterance advised (`push_left`), and whether its score was
    /// feedback too; `None` when it advised nothing or the condition takes no advice.
    pub last_advice: Option<(&'a str, bool)>,
    /// Completed episodes of the current block and its episode budget.
    pub episodes: Option<(u32, Option<u32>)>,
    /// Seconds of training left, where the block has a time budget.
    pub time_left: Option<f64>,
    /// The participant's reaction delay measured in practice, seconds (for the
    /// experimenter: the conditions' fitted credit window is centred on it).
    pub reaction_delay: Option<f64>,
}

/// A participant's session: plain state; [`step`] advances it.
pub struct Session {
    protocol: Protocol,
    participant: String,
    number: u32,
    order: Vec<Condition>,
    stages: Vec<Stage>,
    current: usize,
    instruments: BTreeMap<String, Instrument>,
    log: SessionLog,
    training: Option<TrainingLoop>,
    /// Whether a simulated teacher watches the steps ([`Session::watch_steps`]).
    watching: bool,
    problems: Option<String>,
    last_utterance: Option<(String, f64)>,
    last_advice: Option<(String, bool)>,
    ended: Option<Outcome>,
    /// Session time minus the caller's clock: 0 for a new session; a resumed session
    /// continues from its last logged time so the log and the learner's clock never go back.
    time_offset: f64,
    /// The participant's reaction delay from practice ([`Event::ReactionDelayFitted`]).
    reaction_delay: Option<f64>,
    /// The consent screen's text ([`Protocol::consent_text`]).
    consent: String,
    /// Sends the program's diagnostics to the session folder's `tamer-lab.log` while the
    /// session lives (`None` if that file cannot be opened: diagnostics never stop a study).
    _diagnostics: Option<tamer_logging::SessionLogGuard>,
    /// Where each logged record's marker goes, with the sink's clock minus the session
    /// clock ([`crate::markers`]).
    markers: Option<(Arc<dyn MarkerSink>, f64)>,
}

/// A training block's learner state recovered from the log (see [`Event::LearnerRestored`]).
struct Restore {
    inputs: Vec<RestoredInput>,
    episodes: u32,
    training_seconds: f64,
}

/// For every record, whether it belongs to a stretch of training that a resume threw away:
/// the steps and feedback of an episode that was cut off by a crash and then trained again.
/// Exports leave these out; the log keeps them (nothing is ever deleted).
pub fn superseded(records: &[Record]) -> Vec<bool> {
    let mut out = vec![false; records.len()];
    let mut pending: Vec<usize> = Vec::new();
    for (i, r) in records.iter().enumerate() {
        match &r.event {
            Event::StageStarted { .. } | Event::SessionResumed { .. } => {
                for j in pending.drain(..) {
                    out[j] = true;
                }
            }
            Event::EpisodeEnded { .. } | Event::StageCompleted { .. } => pending.clear(),
            Event::EnvStep { .. }
            | Event::TrainingEnded { .. }
            | Event::Evaluation { .. }
            | Event::Feedback { .. }
            | Event::Advice { .. }
            | Event::Key { .. }
            | Event::SpeechStarted { .. }
            | Event::UtteranceScored { .. }
            | Event::UtteranceDiscarded { .. }
            | Event::Halted { .. }
            | Event::Continued { .. }
            | Event::Ignored { .. } => pending.push(i),
            _ => {}
        }
    }
    out
}

/// The learner inputs of stage `stage` up to its last completed episode, over every attempt.
fn restore_point(records: &[Record], stage: usize) -> Option<Restore> {
    let mut committed = Vec::new();
    let mut pending = Vec::new();
    let mut in_stage = false;
    let mut last: Option<(u32, f64)> = None;
    for r in records {
        match &r.event {
            Event::StageStarted { stage: s, .. } => {
                pending.clear();
                in_stage = *s == stage;
            }
            Event::SessionResumed { .. } => {
                pending.clear();
                in_stage = false;
            }
            Event::EnvStep {
                observation,
                action,
                step,
                ..
            } if in_stage => pending.push(RestoredInput::Step {
                time: r.time,
                observation: observation.clone(),
                action: *action,
                starts_episode: *step == 1,
            }),
            Event::Feedback {
                value,
                feedback_time,
                ..
            } if in_stage => pending.push(RestoredInput::Feedback(FeedbackEvent {
                value: *value,
                time: *feedback_time,
            })),
            Event::Advice {
                action,
                advice_time,
                ..
            } if in_stage => pending.push(RestoredInput::Advice(AdviceEvent {
                action: *action,
                time: *advice_time,
            })),
            Event::EpisodeEnded {
                episode,
                training_seconds,
                ..
            } if in_stage => {
                committed.append(&mut pending);
                last = Some((episode + 1, *training_seconds));
            }
            _ => {}
        }
    }
    last.map(|(episodes, training_seconds)| Restore {
        inputs: committed,
        episodes,
        training_seconds,
    })
}

/// The order to show a form's items in, as indices into its items: the file's order, except
/// that its pairwise comparisons are shuffled among their own places. NASA-TLX's procedure
/// presents the 15 pairs in random order, so that no dimension is always judged first.
/// The session seeds it from the protocol seed, the participant number and the stage, so
/// each administration has its own order, the same after a resume, and the log records it.
pub fn item_order(instrument: &Instrument, seed: u64) -> Vec<usize> {
    use rand::SeedableRng;
    use rand::seq::SliceRandom;
    let mut order: Vec<usize> = (0..instrument.items.len()).collect();
    let places: Vec<usize> = order
        .iter()
        .copied()
        .filter(|&i| {
            matches!(
                instrument.items[i].scale,
                tamer_questionnaires::ResponseScale::Pairwise { .. }
            )
        })
        .collect();
    let mut shuffled = places.clone();
    shuffled.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed));
    for (place, item) in places.into_iter().zip(shuffled) {
        order[place] = item;
    }
    order
}

/// Loads every form the session will show, by instrument id.
fn load_instruments(
    protocol: &Protocol,
    order: &[Condition],
) -> Result<BTreeMap<String, Instrument>, StudyError> {
    let mut instruments = BTreeMap::new();
    for stage in stages(protocol, order) {
        if let Stage::Questionnaire { instrument, .. } = stage
            && !instruments.contains_key(&instrument)
        {
            let loaded = protocol.instrument(&instrument)?;
            instruments.insert(instrument, loaded);
        }
    }
    Ok(instruments)
}

impl Session {
    /// Starts a new session for `participant`; refuses an id that already has a log.
    pub fn start(
        protocol: Protocol,
        data_dir: &Path,
        participant: &str,
        clock: &dyn Clock,
    ) -> Result<Self, StudyError> {
        let provenance = Provenance::collect(Build::library(), &protocol, None, None);
        Self::start_recorded(protocol, data_dir, participant, clock, provenance, None)
    }

    /// [`Session::start`], recording `provenance` (the build, the models and the audio
    /// input, which only the program running the session knows) in its first event, and
    /// sending a marker for each record to `markers` ([`crate::markers`]) from that event on.
    pub fn start_recorded(
        protocol: Protocol,
        data_dir: &Path,
        participant: &str,
        clock: &dyn Clock,
        provenance: Provenance,
        markers: Option<Arc<dyn MarkerSink>>,
    ) -> Result<Self, StudyError> {
        let number = participant_number(participant)?;
        crate::record::refuse_shared_number(data_dir, &protocol.id, participant, number)?;
        let order = protocol.order_for(number);
        let path = log_path(data_dir, &protocol.id, participant);
        // Every form is read before the log exists: a broken file refuses the session
        // without using up the participant id.
        let instruments = load_instruments(&protocol, &order)?;
        let log = SessionLog::create(&path, participant)?;
        let mut session =
            Self::assemble(protocol, participant, number, order, instruments, log, 0.0);
        let now = clock.now();
        let provenance = session.attach_markers(markers, now, provenance);
        session.log(
            now,
            Event::SessionStarted {
                protocol: session.protocol.id.clone(),
                protocol_file: session.protocol.source.display().to_string(),
                participant: participant.to_owned(),
                number,
                domain: session.protocol.domain.kind().id().to_owned(),
                order: session.order.clone(),
                protocol_sha256: Some(session.protocol.sha256()),
                protocol_text: Some(session.protocol.text.clone()),
                provenance: Some(Box::new(provenance)),
            },
        )?;
        session.enter(0, clock.now())?;
        Ok(session)
    }

    /// Resumes an interrupted session at its first uncompleted stage. An interrupted
    /// training block continues after its last completed episode with the learner restored
    /// from the log ([`Event::LearnerRestored`]); the session clock continues from the last
    /// logged time.
    ///
    /// The protocol's text must be the one the session started on (or last accepted):
    /// an edited seed, budget or learner would silently train something else. With
    /// `accept_protocol_change` the session continues on the new text, and the log
    /// records the change ([`Event::ProtocolChangeAccepted`]).
    pub fn resume(
        protocol: Protocol,
        data_dir: &Path,
        participant: &str,
        clock: &dyn Clock,
        accept_protocol_change: bool,
    ) -> Result<Self, StudyError> {
        let provenance = Provenance::collect(Build::library(), &protocol, None, None);
        Self::resume_recorded(
            protocol,
            data_dir,
            participant,
            clock,
            accept_protocol_change,
            provenance,
            None,
        )
    }

    /// [`Session::resume`], recording `provenance` in [`Event::SessionResumed`] and sending
    /// markers to `markers` as [`Session::start_recorded`] does.
    pub fn resume_recorded(
        protocol: Protocol,
        data_dir: &Path,
        participant: &str,
        clock: &dyn Clock,
        accept_protocol_change: bool,
        provenance: Provenance,
        markers: Option<Arc<dyn MarkerSink>>,
    ) -> Result<Self, StudyError> {
        let path = log_path(data_dir, &protocol.id, participant);
        let (log, records, torn_bytes) = SessionLog::resume(&path)?;
        let (number, order) = match records.first().map(|r| &r.event) {
            Some(Event::SessionStarted {
                protocol: p,
                participant: who,
                number,
                order,
                ..
            }) => {
                if p != &protocol.id || who != participant {
                    return Err(StudyError::LogMismatch {
                        path,
                        protocol: protocol.id.clone(),
                        participant: participant.to_owned(),
                        found_protocol: p.clone(),
                        found_participant: who.clone(),
                    });
                }
                (*number, order.clone())
            }
            _ => {
                return Err(StudyError::CorruptLog {
                    path,
                    line: 1,
                    message: "the first event is not session_started".into(),
                });
            }
        };
        let ended = records.iter().any(|r| {
            matches!(
                r.event,
                Event::SessionFinished | Event::SessionAborted | Event::ConsentDeclined
            )
        });
        if ended {
            return Err(StudyError::SessionEnded { path });
        }
        let ran_on = records
            .iter()
            .filter_map(|r| match &r.event {
                Event::SessionStarted {
                    protocol_sha256, ..
                } => protocol_sha256.clone(),
                Event::ProtocolChangeAccepted { now, .. } => Some(now.clone()),
                _ => None,
            })
            .next_back();
        let now_sha = protocol.sha256();
        let change = ran_on.filter(|was| was != &now_sha);
        if let Some(was) = &change
            && !accept_protocol_change
        {
            return Err(StudyError::ProtocolChanged {
                path,
                file: protocol.source.display().to_string(),
                was: was.clone(),
                now: now_sha,
            });
        }
        let next = records
            .iter()
            .filter_map(|r| match r.event {
                Event::StageCompleted { stage } => Some(stage + 1),
                _ => None,
            })
            .max()
            .unwrap_or(0);
        let last_time = records.last().map_or(0.0, |r| r.time);
        let offset = (last_time - clock.now()).max(0.0);
        let instruments = load_instruments(&protocol, &order)?;
        let mut session = Self::assemble(
            protocol,
            participant,
            number,
            order,
            instruments,
            log,
            offset,
        );
        let now = session.time(clock);
        let provenance = session.attach_markers(markers, now, provenance);
        if let Some(was) = change {
            session.log(
                now,
                Event::ProtocolChangeAccepted {
                    was,
                    now: now_sha,
                    text: session.protocol.text.clone(),
                },
            )?;
        }
        session.log(
            now,
            Event::SessionResumed {
                stage: next,
                torn_bytes,
                provenance: Some(Box::new(provenance)),
            },
        )?;
        session.reaction_delay = records
            .iter()
            .rev()
            .find_map(|r| match r.event {
                Event::ReactionDelayFitted { delay, .. } => Some(delay),
                _ => None,
            })
            .flatten();
        let restore = match session.stages.get(next) {
            Some(Stage::Training(_)) => restore_point(&records, next),
            _ => None,
        };
        session.enter_with(next, now, restore)?;
        Ok(session)
    }

    fn assemble(
        protocol: Protocol,
        participant: &str,
        number: u32,
        order: Vec<Condition>,
        instruments: BTreeMap<String, Instrument>,
        log: SessionLog,
        time_offset: f64,
    ) -> Self {
        let folder = log.path().parent().unwrap_or(Path::new("."));
        let diagnostics = tamer_logging::attach_session_log(folder)
            .inspect_err(|e| {
                eprintln!(
                    "warning: no diagnostics file in {} ({e}); the session log is unaffected",
                    folder.display()
                );
            })
            .ok();
        tracing::info!(
            protocol = %protocol.id,
            participant,
            log = %log.path().display(),
            "session opened"
        );
        Self {
            _diagnostics: diagnostics,
            stages: stages(&protocol, &order),
            consent: protocol.consent_text(),
            protocol,
            participant: participant.to_owned(),
            number,
            order,
            current: 0,
            instruments,
            log,
            training: None,
            problems: None,
            last_utterance: None,
            last_advice: None,
            ended: None,
            time_offset,
            watching: false,
            reaction_delay: None,
            markers: None,
        }
    }

    /// Sends the marker of every record logged from now on to `sink`, and records the sink
    /// and its clock offset (measured against session time `now`) in `provenance`.
    fn attach_markers(
        &mut self,
        sink: Option<Arc<dyn MarkerSink>>,
        now: f64,
        mut provenance: Provenance,
    ) -> Provenance {
        if let Some(sink) = sink {
            let offset = sink.clock() - now;
            provenance.markers = Some(MarkerStream {
                clock_offset: offset,
                ..sink.describe()
            });
            self.markers = Some((sink, offset));
        }
        provenance
    }

    /// The session clock's time: the caller's clock plus, after a resume, the time the
    /// session had already run. Log times, [`Status`] times and feedback times are on it.
    pub fn time(&self, clock: &dyn Clock) -> f64 {
        clock.now() + self.time_offset
    }

    /// Starts keeping every agent step for [`Session::take_shown_steps`] (for a simulated
    /// teacher; off by default so a session nobody drains does not grow).
    pub fn watch_steps(&mut self) {
        self.watching = true;
        if let Some(t) = self.training.as_mut() {
            t.watch_steps();
        }
    }

    /// The steps shown since the last call (empty unless [`Session::watch_steps`] was
    /// called), on the block's clock.
    pub fn take_shown_steps(&mut self) -> Vec<ShownStep> {
        self.training
            .as_mut()
            .map(TrainingLoop::take_shown_steps)
            .unwrap_or_default()
    }

    /// The training block in progress, if the session is in one.
    pub fn training(&self) -> Option<&TrainingLoop> {
        self.training.as_ref()
    }

    /// Sets when the log is forced to disk (default: after every event; see [`Durability`]).
    pub fn set_durability(&mut self, durability: Durability) {
        self.log.set_durability(durability);
    }

    /// Which stage the session is at (an index into [`Session::stages`]).
    pub fn current_stage(&self) -> usize {
        self.current
    }

    /// The participant id.
    pub fn participant(&self) -> &str {
        &self.participant
    }

    /// The participant's condition order.
    pub fn order(&self) -> &[Condition] {
        &self.order
    }

    /// The stage list.
    pub fn stages(&self) -> &[Stage] {
        &self.stages
    }

    /// The protocol.
    pub fn protocol(&self) -> &Protocol {
        &self.protocol
    }

    /// How the session ended, once it has.
    pub fn outcome(&self) -> Option<Outcome> {
        self.ended
    }

    /// The log file.
    pub fn log_path(&self) -> &Path {
        self.log.path()
    }

    /// Appends `event` to the log, then sends its marker, if it has one, to the marker sink.
    fn log(&mut self, time: f64, event: Event) -> Result<Record, StudyError> {
        let record = self.log.append(time, event)?;
        if let Some((sink, offset)) = &self.markers
            && let Some(marker) = crate::markers::marker_for(&record)
            && let Err(problem) = sink.send(&marker.text, marker.time + offset)
        {
            tracing::warn!(marker = %marker.text, "marker not sent: {problem}");
        }
        Ok(record)
    }

    /// Moves to stage `index`, logging it and preparing its state.
    fn enter(&mut self, index: usize, now: f64) -> Result<(), StudyError> {
        self.enter_with(index, now, None)
    }

    /// [`Session::enter`], restoring a training block's learner and progress if given.
    fn enter_with(
        &mut self,
        index: usize,
        now: f64,
        restore: Option<Restore>,
    ) -> Result<(), StudyError> {
        self.current = index;
        self.training = None;
        self.problems = None;
        let Some(stage) = self.stages.get(index).cloned() else {
            return self.end(now, Outcome::Finished);
        };
        tracing::info!(stage = index, name = %stage.name(), time = now, "stage started");
        self.log(
            now,
            Event::StageStarted {
                stage: index,
                name: stage.name(),
            },
        )?;
        if let Stage::Training(block) = stage {
            let mut learner = match block {
                Block::Practice(_) => self.protocol.practice_learner(),
                Block::Condition(c) => self.protocol.learner_for(c),
            };
            if let (Block::Condition(_), true, Some(delay)) =
                (block, learner.credit.fit_to_teacher, self.reaction_delay)
            {
                learner.credit = learner.credit.fitted_to(delay);
            }
            let (episodes, seconds) = self.budget(block);
            let steps = (matches!(block, Block::Practice(_))
                && self.protocol.practice.unit == PracticeUnit::Steps)
                .then_some(u64::from(self.protocol.practice.iterations));
            let setup = BlockSetup {
                block,
                learner,
                env: self.protocol.domain.make()?,
                eval_env: self.protocol.domain.make()?,
                seeds: RunSeeds::new(self.protocol.seed, u64::from(self.number)).block(block),
                step_seconds: 1.0 / self.protocol.step_rate_hz,
                key_pause_seconds: self.protocol.pauses.key_pause_seconds,
                budget: Budget {
                    episodes,
                    seconds,
                    steps,
                },
                keys: self.protocol.keys.clone(),
            };
            let mut training = TrainingLoop::new(setup, now)?;
            if self.watching {
                training.watch_steps();
            }
            if let Some(restore) = restore {
                let report = training.restore(
                    &restore.inputs,
                    restore.episodes,
                    restore.training_seconds,
                )?;
                self.log(
                    now,
                    Event::LearnerRestored {
                        stage: index,
                        episodes: restore.episodes,
                        replayed_steps: report.steps,
                        replayed_feedback: report.feedback,
                        mismatched_actions: report.mismatched_actions,
                    },
                )?;
            }
            self.training = Some(training);
            self.advance(now)?;
        }
        Ok(())
    }

    fn complete_stage(&mut self, now: f64) -> Result<(), StudyError> {
        let stage = self.current;
        self.log(now, Event::StageCompleted { stage })?;
        self.log.sync()?;
        self.enter(stage + 1, now)
    }

    fn end(&mut self, now: f64, outcome: Outcome) -> Result<(), StudyError> {
        self.training = None;
        self.ended = Some(outcome);
        tracing::info!(?outcome, time = now, "session ended");
        let event = match outcome {
            Outcome::Finished => Event::SessionFinished,
            Outcome::ConsentDeclined => Event::ConsentDeclined,
            Outcome::Aborted => Event::SessionAborted,
        };
        self.log(now, event)?;
        self.log.sync()
    }

    fn ignore(&mut self, now: f64, input: String, reason: &str) -> Result<(), StudyError> {
        self.log(
            now,
            Event::Ignored {
                input,
                reason: reason.to_owned(),
            },
        )
        .map(drop)
    }

    /// The training budget of the current block: (episodes, seconds).
    fn budget(&self, block: Block) -> (Option<u32>, Option<f64>) {
        match block {
            Block::Practice(_) => match self.protocol.practice.unit {
                PracticeUnit::Episodes => (Some(self.protocol.practice.iterations), None),
                PracticeUnit::Steps => (None, None),
            },
            Block::Condition(_) => (
                self.protocol.training.episodes,
                self.protocol.training.minutes.map(|m| m * 60.0),
            ),
        }
    }

    /// Steps the environment up to `now` at the step rate, honouring halts and the budget.
    fn advance(&mut self, now: f64) -> Result<(), StudyError> {
        let Some(t) = self.training.as_mut() else {
            return Ok(());
        };
        let ended = t.advance(now)?;
        self.log_loop_events(None)?;
        match ended {
            Some(reason) => self.finish_training(now, reason),
            None => Ok(()),
        }
    }

    /// Logs what the training loop reports; feedback is logged as from `source`.
    fn log_loop_events(
        &mut self,
        source: Option<(FeedbackSource, Option<&str>)>,
    ) -> Result<(), StudyError> {
        let Some(t) = self.training.as_mut() else {
            return Ok(());
        };
        let condition = t.block().logged();
        for event in t.take_events() {
            let (time, event) = match event {
                LoopEvent::Step {
                    time,
                    episode,
                    step,
                    observation,
                    action,
                    reward,
                    done,
                } => (
                    time,
                    Event::EnvStep {
                        condition,
                        episode,
                        step,
                        observation,
                        action,
                        reward,
                        done,
                    },
                ),
                LoopEvent::EpisodeEnded {
                    time,
                    episode,
                    episode_return,
                    steps,
                    training_seconds,
                } => (
                    time,
                    Event::EpisodeEnded {
                        condition,
                        episode,
                        episode_return,
                        steps,
                        training_seconds,
                    },
                ),
                LoopEvent::Halted {
                    time,
                    reason,
                    until,
                } => (time, Event::Halted { reason, until }),
                LoopEvent::Continued { time, reason } => (time, Event::Continued { reason }),
                LoopEvent::Feedback {
                    time,
                    value,
                    feedback_time,
                    step,
                    credited_pairs,
                } => {
                    let (source, transcript) = source.expect("feedback comes from an input");
                    (
                        time,
                        Event::Feedback {
                            condition,
                            source,
                            value,
                            feedback_time,
                            step,
                            transcript: transcript.map(str::to_owned),
                            credited_pairs,
                        },
                    )
                }
                LoopEvent::Advice {
                    time,
                    action,
                    action_name,
                    advice_time,
                    step,
                    credited_pairs,
                    judged,
                } => {
                    self.last_advice = Some((action_name.clone(), judged));
                    let transcript = source.and_then(|(_, t)| t).map(str::to_owned);
                    (
                        time,
                        Event::Advice {
                            condition,
                            action,
                            action_name,
                            advice_time,
                            step,
                            transcript,
                            credited_pairs,
                            judged,
                        },
                    )
                }
            };
            self.log(time, event)?;
        }
        Ok(())
    }

    /// Applies a training input to the block and logs what it did.
    fn train(
        &mut self,
        now: f64,
        input: BlockInput,
        source: Option<(FeedbackSource, Option<&str>)>,
        what: String,
    ) -> Result<(), StudyError> {
        let t = self.training.as_mut().expect("training");
        let applied = t.apply(now, input)?;
        let ended = t.ended();
        self.log_loop_events(source)?;
        if let Applied::Ignored(reason) = applied {
            self.ignore(now, what, reason)?;
        }
        match ended {
            Some(reason) => self.finish_training(now, reason),
            None => Ok(()),
        }
    }

    /// Ends the current block: logs it, evaluates a condition's agent, moves on.
    fn finish_training(&mut self, now: f64, reason: EndReason) -> Result<(), StudyError> {
        let mut t = self.training.take().expect("training");
        self.log(
            now,
            Event::TrainingEnded {
                condition: t.block().logged(),
                episodes: t.episode(),
                seconds: t.training_seconds(now),
                reason,
            },
        )?;
        if matches!(t.block(), Block::Practice(_)) {
            self.fit_reaction_delay(now, &t)?;
        }
        if let Block::Condition(condition) = t.block() {
            let returns = t.evaluate(self.protocol.evaluation.runs)?.returns;
            let mean_return = returns.iter().sum::<f64>() / returns.len() as f64;
            self.log(
                now,
                Event::Evaluation {
                    condition,
                    returns,
                    mean_return,
                },
            )?;
        }
        let stage = self.current;
        self.log(now, Event::StageCompleted { stage })?;
        self.log.sync()?;
        self.enter(stage + 1, now)
    }

    /// Measures the participant's reaction delay from practice and logs it, when a
    /// condition's learner is to be fitted to it.
    fn fit_reaction_delay(&mut self, now: f64, practice: &TrainingLoop) -> Result<(), StudyError> {
        let wanted = self
            .order
            .iter()
            .any(|&c| self.protocol.learner_for(c).credit.fit_to_teacher);
        if !wanted {
            return Ok(());
        }
        let oracle = tamer_teacher::oracle_for(self.protocol.domain.kind());
        let fit = practice.practice_fit(oracle.as_ref());
        self.reaction_delay = fit.as_ref().map(|f| f.delay);
        self.log(
            now,
            Event::ReactionDelayFitted {
                delay: self.reaction_delay,
                correlation: fit.as_ref().map(|f| f.correlation),
                events: practice.practice_feedback_events(),
            },
        )
        .map(drop)
    }

    /// What to show now.
    pub fn view(&self, clock: &dyn Clock) -> View<'_> {
        let texts = &self.protocol.texts;
        let screen = match (self.ended, self.stages.get(self.current)) {
            (Some(outcome), _) => Screen::Ended(outcome),
            (None, None) => Screen::Ended(Outcome::Finished),
            (None, Some(stage)) => match stage {
                Stage::Welcome => Screen::Welcome {
                    text: &self.consent,
                },
                Stage::Questionnaire {
                    instrument,
                    condition,
                } => Screen::Questionnaire {
                    instrument: &self.instruments[instrument],
                    item_order: self.item_order(&self.instruments[instrument]),
                    condition: *condition,
                    problems: self.problems.as_deref(),
                },
                Stage::Instructions(block) => {
                    let c = block.condition();
                    let mut text = match block {
                        Block::Practice(_) => format!("{}\n\n", texts.practice),
                        Block::Condition(_) => String::new(),
                    };
                    text.push_str(if c.spoken() {
                        &texts.speech
                    } else {
                        &texts.keys
                    });
                    if c.pauses() {
                        text.push_str("\n\n");
                        text.push_str(&texts.pauses);
                    }
                    if c.spoken() && self.protocol.learner_for(c).advice.enabled {
                        text.push_str("\n\n");
                        text.push_str(&texts.advice);
                    }
                    Screen::Instructions {
                        block: *block,
                        text,
                    }
                }
                Stage::Training(block) => Screen::Training { block: *block },
                Stage::Debrief => Screen::Debrief {
                    text: &texts.debrief,
                },
            },
        };
        let t = self.training.as_ref();
        let status = match t {
            None => Status::NotTraining,
            Some(t) if t.experimenter_paused() => Status::PausedByExperimenter,
            Some(t) => match t.halt() {
                Some(Halt::Key { until }) => Status::PausedAfterKey { until },
                Some(Halt::Speaking { since }) => Status::PausedWhileSpeaking { since },
                None => Status::Running,
            },
        };
        let (episodes, time_left) = match t {
            None => (None, None),
            Some(t) => {
                let (e, s) = self.budget(t.block());
                let used = t.training_seconds(self.time(clock));
                (Some((t.episode(), e)), s.map(|s| (s - used).max(0.0)))
            }
        };
        View {
            screen,
            stage: (self.current.min(self.stages.len()), self.stages.len()),
            status,
            snapshot: t.map(TrainingLoop::snapshot),
            last_utterance: self.last_utterance.as_ref().map(|(s, v)| (s.as_str(), *v)),
            last_advice: self.last_advice.as_ref().map(|(a, j)| (a.as_str(), *j)),
            episodes,
            time_left,
            reaction_delay: self.reaction_delay,
        }
    }
}

/// Advances the session by one input at the clock's current time.
///
/// The environment first catches up to now (steps due before the input happen first), then
/// the input is applied. After the session has ended every input is ignored. Times inside
/// inputs (utterance onsets and ends) are on the caller's clock, like `clock`.
pub fn step(session: &mut Session, input: Input, clock: &dyn Clock) -> Result<(), StudyError> {
    if session.ended.is_some() {
        return Ok(());
    }
    let now = session.time(clock);
    session.advance(now)?;
    match input {
        Input::Tick => Ok(()),
        Input::Experimenter(command) => session.on_experimenter(now, command),
        Input::Key(key) => session.on_key(now, key),
        Input::Utterance(u) => session.on_utterance(now, u.shifted(session.time_offset), None),
        Input::Recorded(u, recording) => {
            session.on_utterance(now, u.shifted(session.time_offset), Some(&recording))
        }
        Input::Consent(yes) => session.on_consent(now, yes),
        Input::Continue => session.on_continue(now),
        Input::Answers(answers) => session.on_answers(now, answers),
    }
}

impl Session {
    fn stage(&self) -> &Stage {
        &self.stages[self.current]
    }

    fn on_consent(&mut self, now: f64, yes: bool) -> Result<(), StudyError> {
        match (self.stage(), yes) {
            (Stage::Welcome, true) => self.complete_stage(now),
            (Stage::Welcome, false) => self.end(now, Outcome::ConsentDeclined),
            _ => self.ignore(now, format!("Consent({yes})"), "not used on this screen"),
        }
    }

    fn on_continue(&mut self, now: f64) -> Result<(), StudyError> {
        match self.stage() {
            Stage::Instructions(_) => self.complete_stage(now),
            Stage::Debrief => {
                let stage = self.current;
                self.log(now, Event::StageCompleted { stage })?;
                self.end(now, Outcome::Finished)
            }
            _ => self.ignore(now, "Continue".into(), "not used on this screen"),
        }
    }

    /// The order this stage's form shows its items in: see [`item_order`].
    fn item_order(&self, instrument: &Instrument) -> Vec<usize> {
        let stage = u64::try_from(self.current).unwrap_or(u64::MAX);
        let seed = self.protocol.seed
            ^ u64::from(self.number).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ stage.rotate_left(32);
        item_order(instrument, seed)
    }

    fn on_answers(&mut self, now: f64, answers: Answers) -> Result<(), StudyError> {
        let Stage::Questionnaire {
            instrument,
            condition,
        } = self.stage().clone()
        else {
            return self.ignore(now, "answers".into(), "not used on this screen");
        };
        let form = &self.instruments[&instrument];
        let item_order = self
            .item_order(form)
            .into_iter()
            .map(|i| form.items[i].id.clone())
            .collect();
        match form.score(&answers) {
            Ok(scores) => {
                self.log(
                    now,
                    Event::Questionnaire {
                        instrument,
                        condition,
                        answers,
                        scores,
                        item_order,
                    },
                )?;
                self.complete_stage(now)
            }
            Err(e @ QuestionnaireError::Answers { .. }) => {
                let problems = e.to_string();
                self.log(
                    now,
                    Event::AnswersRejected {
                        instrument,
                        problems: problems.clone(),
                    },
                )?;
                self.problems = Some(problems);
                Ok(())
            }
            Err(e) => Err(e.into()),
        }
    }

    fn on_key(&mut self, now: f64, key: String) -> Result<(), StudyError> {
        if self.training.is_none() {
            return self.ignore(now, format!("Key({key:?})"), "not used on this screen");
        }
        self.log(now, Event::Key { key: key.clone() })?;
        let what = format!("key {key}");
        self.train(
            now,
            BlockInput::Key(key),
            Some((FeedbackSource::Key, None)),
            what,
        )
    }

    fn on_utterance(
        &mut self,
        now: f64,
        u: UtteranceEvent,
        recording: Option<&Recording>,
    ) -> Result<(), StudyError> {
        let Some(training) = &self.training else {
            return self.ignore(now, format!("Utterance({u:?})"), "not used on this screen");
        };
        let block = match training.block() {
            Block::Practice(_) => "practice",
            Block::Condition(c) => c.id(),
        };
        // The file first, so that the record never names a file that is not whole on disk.
        let audio = match (&u, recording) {
            (UtteranceEvent::SpeechStarted { .. }, _) | (_, None) => None,
            (_, Some(_)) if !self.protocol.save_utterance_audio => None,
            (_, Some(r)) => Some(crate::recordings::save(
                self.log.path(),
                block,
                self.log.next_seq()?,
                r,
            )?),
        };
        let event = match &u {
            UtteranceEvent::SpeechStarted { onset } => Event::SpeechStarted { onset: *onset },
            UtteranceEvent::Discarded { onset, end, reason } => Event::UtteranceDiscarded {
                onset: *onset,
                end: *end,
                reason: reason.clone(),
                audio,
            },
            UtteranceEvent::Scored {
                transcript,
                score,
                onset,
                end,
            } => Event::UtteranceScored {
                transcript: transcript.clone(),
                score: *score,
                onset: *onset,
                end: *end,
                audio,
            },
        };
        self.log(now, event)?;
        let transcript = match &u {
            UtteranceEvent::Scored {
                transcript, score, ..
            } => {
                let spoken = self
                    .training
                    .as_ref()
                    .is_some_and(|t| t.block().condition().spoken());
                if spoken && score.is_finite() {
                    self.last_utterance = Some((transcript.clone(), score.clamp(-2.0, 2.0)));
                    self.last_advice = None;
                }
                Some(transcript.clone())
            }
            _ => None,
        };
        self.train(
            now,
            BlockInput::Utterance(u),
            Some((FeedbackSource::Speech, transcript.as_deref())),
            "utterance".into(),
        )
    }

    fn on_experimenter(
        &mut self,
        now: f64,
        command: ExperimenterCommand,
    ) -> Result<(), StudyError> {
        self.log(now, Event::Experimenter { command })?;
        match command {
            ExperimenterCommand::Abort => self.end(now, Outcome::Aborted),
            _ if self.training.is_some() => {
                self.train(now, BlockInput::Experimenter(command), None, String::new())
            }
            _ => Ok(()),
        }
    }
}
