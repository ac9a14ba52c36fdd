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
use crate::protocol::{PracticeUnit, Protocol};
use crate::record::{Durability, Event, FeedbackSource, Record, SessionLog, log_path};
use crate::{StudyError, participant_number};
use std::collections::BTreeMap;
use std::path::Path;
use tamer_env::{Environment, Snapshot};
use tamer_learner::{Condition, FeedbackEvent, Learner};
use tamer_questionnaires::{Answers, Instrument, QuestionnaireError};
use tamer_teacher::PracticeLog;

/// What the speech pipeline reports about an utterance (the seam to tamer-speech).
#[derive(Clone, Debug, PartialEq)]
pub enum UtteranceEvent {
    /// The microphone heard speech start at `onset` (seconds on the session clock).
    SpeechStarted {
        /// Speech onset.
        onset: f64,
    },
    /// The utterance was transcribed and scored.
    Scored {
        /// What was heard.
        transcript: String,
        /// Sentiment score; clamped into [-2, 2] for the learner, logged as given.
        score: f64,
        /// Speech onset: the time the feedback is credited from.
        onset: f64,
        /// Speech end.
        end: f64,
    },
    /// The utterance gives no feedback: it held no words, or the transcriber failed on it.
    /// Ends a speaking halt like [`UtteranceEvent::Scored`] does.
    Discarded {
        /// Speech onset.
        onset: f64,
        /// Speech end.
        end: f64,
        /// Why, for the log (e.g. `no words`).
        reason: String,
    },
}

/// One agent step as the participant saw it, for a simulated teacher watching the session
/// (see [`Session::watch_steps`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ShownStep {
    /// The block's condition (`None` in practice).
    pub condition: Option<Condition>,
    /// Session time the step was shown.
    pub time: f64,
    /// The observation the action was chosen in.
    pub observation: Vec<f64>,
    /// The action taken.
    pub action: usize,
}

/// What the experimenter can do at any time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExperimenterCommand {
    /// Halt the simulation (training time stops counting).
    Pause,
    /// Continue after [`ExperimenterCommand::Pause`].
    Resume,
    /// End the current training now: evaluate, then the questionnaires.
    SkipToQuestionnaire,
    /// End the session.
    Abort,
}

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
    /// An experimenter command.
    Experimenter(ExperimenterCommand),
}

/// A block of training: the practice or one condition.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Block {
    /// Practice, with the practice condition's channel; not data.
    Practice(Condition),
    /// One of the participant's conditions.
    Condition(Condition),
}

impl Block {
    /// The condition whose channel and learner the block uses.
    pub fn condition(self) -> Condition {
        match self {
            Block::Practice(c) | Block::Condition(c) => c,
        }
    }

    /// The condition as logged: `None` for practice.
    fn logged(self) -> Option<Condition> {
        match self {
            Block::Practice(_) => None,
            Block::Condition(c) => Some(c),
        }
    }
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
    /// Completed episodes of the current block and its episode budget.
    pub episodes: Option<(u32, Option<u32>)>,
    /// Seconds of training left, where the block has a time budget.
    pub time_left: Option<f64>,
    /// The participant's reaction delay measured in practice, seconds (for the
    /// experimenter: the conditions' fitted credit window is centred on it).
    pub reaction_delay: Option<f64>,
}

/// Halts of the simulation while training.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Halt {
    Key { until: f64 },
    Speaking { since: f64 },
}

/// The live state of a training block.
struct Training {
    block: Block,
    env: Box<dyn Environment>,
    learner: Learner,
    episode: u32,
    episode_return: f64,
    next_step_at: f64,
    /// Training seconds counted so far (experimenter pauses excluded) and when last counted.
    active_seconds: f64,
    counted_until: f64,
    halt: Option<Halt>,
    experimenter_paused: bool,
    steps: u64,
    seed: u64,
    /// What practice showed and heard, for the reaction-delay fit (practice only).
    practice: Option<PracticeLog>,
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
    training: Option<Training>,
    problems: Option<String>,
    last_utterance: Option<(String, f64)>,
    ended: Option<Outcome>,
    /// Session time minus the caller's clock: 0 for a new session; a resumed session
    /// continues from its last logged time so the log and the learner's clock never go back.
    time_offset: f64,
    /// Steps kept for [`Session::take_shown_steps`], when watching.
    shown: Option<Vec<ShownStep>>,
    /// The participant's reaction delay from practice ([`Event::ReactionDelayFitted`]).
    reaction_delay: Option<f64>,
}

/// A training block's learner state recovered from the log (see [`Event::LearnerRestored`]).
struct Restore {
    inputs: Vec<LearnerInput>,
    episodes: u32,
    training_seconds: f64,
}

/// One logged call into the learner, in log order.
enum LearnerInput {
    Step {
        time: f64,
        observation: Vec<f64>,
        action: usize,
    },
    Feedback(FeedbackEvent),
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
                ..
            } if in_stage => pending.push(LearnerInput::Step {
                time: r.time,
                observation: observation.clone(),
                action: *action,
            }),
            Event::Feedback {
                value,
                feedback_time,
                ..
            } if in_stage => pending.push(LearnerInput::Feedback(FeedbackEvent {
                value: *value,
                time: *feedback_time,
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

/// Mixes seeds (splitmix64 finaliser) so nearby inputs give unrelated seeds.
fn mix(parts: &[u64]) -> u64 {
    parts.iter().fold(0x9E37_79B9_7F4A_7C15u64, |acc, &p| {
        let mut z = acc ^ p.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    })
}

impl Session {
    /// Starts a new session for `participant`; refuses an id that already has a log.
    pub fn start(
        protocol: Protocol,
        data_dir: &Path,
        participant: &str,
        clock: &dyn Clock,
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
        session.log(
            clock.now(),
            Event::SessionStarted {
                protocol: session.protocol.id.clone(),
                protocol_file: session.protocol.source.display().to_string(),
                participant: participant.to_owned(),
                number,
                domain: session.protocol.domain.kind().id().to_owned(),
                order: session.order.clone(),
            },
        )?;
        session.enter(0, clock.now())?;
        Ok(session)
    }

    /// Resumes an interrupted session at its first uncompleted stage. An interrupted
    /// training block continues after its last completed episode with the learner restored
    /// from the log ([`Event::LearnerRestored`]); the session clock continues from the last
    /// logged time.
    pub fn resume(
        protocol: Protocol,
        data_dir: &Path,
        participant: &str,
        clock: &dyn Clock,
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
        session.log(
            now,
            Event::SessionResumed {
                stage: next,
                torn_bytes,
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
        Self {
            stages: stages(&protocol, &order),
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
            ended: None,
            time_offset,
            shown: None,
            reaction_delay: None,
        }
    }

    /// The session clock's time: the caller's clock plus, after a resume, the time the
    /// session had already run. Log times, [`Status`] times and feedback times are on it.
    pub fn time(&self, clock: &dyn Clock) -> f64 {
        clock.now() + self.time_offset
    }

    /// Starts keeping every agent step for [`Session::take_shown_steps`] (for a simulated
    /// teacher; off by default so a session nobody drains does not grow).
    pub fn watch_steps(&mut self) {
        self.shown.get_or_insert_with(Vec::new);
    }

    /// The steps shown since the last call (empty unless [`Session::watch_steps`] was called).
    pub fn take_shown_steps(&mut self) -> Vec<ShownStep> {
        self.shown.as_mut().map(std::mem::take).unwrap_or_default()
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

    fn log(&mut self, time: f64, event: Event) -> Result<Record, StudyError> {
        self.log.append(time, event)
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
        self.log(
            now,
            Event::StageStarted {
                stage: index,
                name: stage.name(),
            },
        )?;
        if let Stage::Training(block) = stage {
            let c = block.condition();
            let mut spec_learner = self.protocol.learner_for(c);
            if let (Block::Condition(_), true, Some(delay)) = (
                block,
                spec_learner.credit.fit_to_teacher,
                self.reaction_delay,
            ) {
                spec_learner.credit = spec_learner.credit.fitted_to(delay);
            }
            let mut practice = matches!(block, Block::Practice(_)).then(PracticeLog::default);
            let seed = mix(&[self.protocol.seed, u64::from(self.number), index as u64]);
            let mut env = self.protocol.domain.make()?;
            let mut learner = Learner::new(spec_learner, env.spec(), seed)?;
            let (mut episode, mut active_seconds, mut steps) = (0, 0.0, 0);
            if let Some(restore) = restore {
                let (mut feedback, mut mismatched) = (0, 0);
                for input in &restore.inputs {
                    match input {
                        LearnerInput::Step {
                            time,
                            observation,
                            action,
                        } => {
                            if let Some(log) = practice.as_mut() {
                                log.record_step(*time, observation, *action);
                            }
                            let chosen = learner.act(observation)?;
                            mismatched += u64::from(chosen != *action);
                            learner.record_step(observation, *action, *time)?;
                            learner.on_env_step()?;
                            steps += 1;
                        }
                        LearnerInput::Feedback(event) => {
                            if let Some(log) = practice.as_mut() {
                                log.record_feedback(*event);
                            }
                            learner.give_feedback(*event)?;
                            feedback += 1;
                        }
                    }
                }
                (episode, active_seconds) = (restore.episodes, restore.training_seconds);
                self.log(
                    now,
                    Event::LearnerRestored {
                        stage: index,
                        episodes: episode,
                        replayed_steps: steps,
                        replayed_feedback: feedback,
                        mismatched_actions: mismatched,
                    },
                )?;
            }
            env.reset(mix(&[seed, u64::from(episode)]), None)?;
            self.training = Some(Training {
                block,
                env,
                learner,
                episode,
                episode_return: 0.0,
                next_step_at: now,
                active_seconds,
                counted_until: now,
                halt: None,
                experimenter_paused: false,
                steps,
                seed,
                practice,
            });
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
        let event = match outcome {
            Outcome::Finished => Event::SessionFinished,
            Outcome::ConsentDeclined => Event::ConsentDeclined,
            Outcome::Aborted => Event::SessionAborted,
        };
        self.log(now, event)?;
        self.log.sync()
    }

    /// Ends a language-with-pauses halt: stepping continues from `now`.
    fn end_speaking_halt(&mut self, now: f64) -> Result<(), StudyError> {
        let Some(t) = self.training.as_mut() else {
            return Ok(());
        };
        if matches!(t.halt, Some(Halt::Speaking { .. })) {
            t.halt = None;
            t.next_step_at = t.next_step_at.max(now);
            self.log(
                now,
                Event::Continued {
                    reason: "speaking".into(),
                },
            )?;
        }
        Ok(())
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
        let dt = 1.0 / self.protocol.step_rate_hz;
        loop {
            let Some(t) = self.training.as_mut() else {
                return Ok(());
            };
            if !t.experimenter_paused {
                t.active_seconds += (now - t.counted_until).max(0.0);
            }
            t.counted_until = t.counted_until.max(now);
            if let Some(Halt::Key { until }) = t.halt
                && until <= now
            {
                t.halt = None;
                t.next_step_at = t.next_step_at.max(until);
                self.log(
                    until,
                    Event::Continued {
                        reason: "key-pause".into(),
                    },
                )?;
                continue;
            }
            let block = t.block;
            let (episodes, seconds) = self.budget(block);
            let t = self.training.as_ref().expect("training");
            let practice_steps = matches!(block, Block::Practice(_))
                && self.protocol.practice.unit == PracticeUnit::Steps
                && t.steps >= u64::from(self.protocol.practice.iterations);
            let reason = if practice_steps || episodes.is_some_and(|e| t.episode >= e) {
                Some("episodes")
            } else if seconds.is_some_and(|s| t.active_seconds >= s) {
                Some("minutes")
            } else {
                None
            };
            if let Some(reason) = reason {
                return self.finish_training(now, reason);
            }
            if t.halt.is_some() || t.experimenter_paused || t.next_step_at > now {
                return Ok(());
            }
            let at = t.next_step_at;
            self.env_step(at)?;
            if let Some(t) = self.training.as_mut() {
                t.next_step_at = at + dt;
            }
        }
    }

    /// One agent step shown at time `at`.
    fn env_step(&mut self, at: f64) -> Result<(), StudyError> {
        let t = self.training.as_mut().expect("training");
        let obs = t.env.observation();
        let action = t.learner.act(obs.as_slice())?;
        t.learner.record_step(obs.as_slice(), action, at)?;
        let result = t.env.step(action)?;
        t.learner.on_env_step()?;
        t.steps += 1;
        t.episode_return += result.reward;
        let condition = t.block.logged();
        let (episode, step) = (t.episode, t.env.elapsed_steps());
        let done = result.done();
        let mut ended = None;
        if done {
            ended = Some(Event::EpisodeEnded {
                condition,
                episode,
                episode_return: t.episode_return,
                steps: step,
                training_seconds: t.active_seconds,
            });
            t.episode += 1;
            t.episode_return = 0.0;
            let seed = mix(&[t.seed, u64::from(t.episode)]);
            t.env.reset(seed, None)?;
        }
        if let Some(log) = t.practice.as_mut() {
            log.record_step(at, obs.as_slice(), action);
        }
        if let Some(shown) = self.shown.as_mut() {
            shown.push(ShownStep {
                condition,
                time: at,
                observation: obs.as_slice().to_vec(),
                action,
            });
        }
        self.log(
            at,
            Event::EnvStep {
                condition,
                episode,
                step,
                observation: obs.as_slice().to_vec(),
                action,
                reward: result.reward,
                done,
            },
        )?;
        if let Some(event) = ended {
            self.log(at, event)?;
        }
        Ok(())
    }

    /// Ends the current block: logs it, evaluates a condition's agent, moves on.
    fn finish_training(&mut self, now: f64, reason: &str) -> Result<(), StudyError> {
        let t = self.training.take().expect("training");
        self.log(
            now,
            Event::TrainingEnded {
                condition: t.block.logged(),
                episodes: t.episode,
                seconds: t.active_seconds,
                reason: reason.to_owned(),
            },
        )?;
        if let Some(log) = &t.practice {
            self.fit_reaction_delay(now, log)?;
        }
        if let Block::Condition(condition) = t.block {
            let returns = self.evaluate(&t)?;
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
    fn fit_reaction_delay(&mut self, now: f64, log: &PracticeLog) -> Result<(), StudyError> {
        let kind = self.protocol.domain.kind();
        let wanted = self
            .order
            .iter()
            .any(|&c| self.protocol.learner_for(c).credit.fit_to_teacher);
        if !wanted {
            return Ok(());
        }
        let oracle = tamer_teacher::simulation::oracle_for(kind).map_err(|e| StudyError::Io {
            path: self.log.path().to_path_buf(),
            source: std::io::Error::other(format!("building the {} oracle: {e}", kind.id())),
        })?;
        let fit = log.fit(oracle.as_ref());
        self.reaction_delay = fit.as_ref().map(|f| f.delay);
        self.log(
            now,
            Event::ReactionDelayFitted {
                delay: self.reaction_delay,
                correlation: fit.as_ref().map(|f| f.correlation),
                events: log.feedback_events(),
            },
        )
        .map(drop)
    }

    /// The paper's agent score: greedy episodes on fresh environments, their returns.
    fn evaluate(&self, t: &Training) -> Result<Vec<f64>, StudyError> {
        let mut env = self.protocol.domain.make()?;
        let mut returns = Vec::with_capacity(self.protocol.evaluation.runs as usize);
        for run in 0..self.protocol.evaluation.runs {
            let mut obs = env.reset(mix(&[t.seed, 0xE7A1, u64::from(run)]), None)?;
            let mut total = 0.0;
            loop {
                let action = t.learner.greedy_action(obs.as_slice())?;
                let step = env.step(action)?;
                total += step.reward;
                obs = step.observation;
                if step.done() {
                    break;
                }
            }
            returns.push(total);
        }
        Ok(returns)
    }

    fn feedback(
        &mut self,
        now: f64,
        source: FeedbackSource,
        value: f64,
        time: f64,
        transcript: Option<String>,
    ) -> Result<(), StudyError> {
        let t = self.training.as_mut().expect("training");
        let event = FeedbackEvent { value, time };
        let report = t.learner.give_feedback(event)?;
        if let Some(log) = t.practice.as_mut() {
            log.record_feedback(event);
        }
        let (condition, step) = (t.block.logged(), t.steps);
        self.log(
            now,
            Event::Feedback {
                condition,
                source,
                value,
                feedback_time: time,
                step,
                transcript,
                credited_pairs: report.credited_pairs,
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
                    text: &texts.welcome,
                },
                Stage::Questionnaire {
                    instrument,
                    condition,
                } => Screen::Questionnaire {
                    instrument: &self.instruments[instrument],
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
            Some(t) if t.experimenter_paused => Status::PausedByExperimenter,
            Some(t) => match t.halt {
                Some(Halt::Key { until }) => Status::PausedAfterKey { until },
                Some(Halt::Speaking { since }) => Status::PausedWhileSpeaking { since },
                None => Status::Running,
            },
        };
        let (episodes, time_left) = match t {
            None => (None, None),
            Some(t) => {
                let (e, s) = self.budget(t.block);
                let pending = if t.experimenter_paused {
                    0.0
                } else {
                    (self.time(clock) - t.counted_until).max(0.0)
                };
                (
                    Some((t.episode, e)),
                    s.map(|s| (s - t.active_seconds - pending).max(0.0)),
                )
            }
        };
        View {
            screen,
            stage: (self.current.min(self.stages.len()), self.stages.len()),
            status,
            snapshot: t.map(|t| t.env.snapshot()),
            last_utterance: self.last_utterance.as_ref().map(|(s, v)| (s.as_str(), *v)),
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
    let offset = session.time_offset;
    let input = match input {
        Input::Utterance(u) => Input::Utterance(match u {
            UtteranceEvent::SpeechStarted { onset } => UtteranceEvent::SpeechStarted {
                onset: onset + offset,
            },
            UtteranceEvent::Scored {
                transcript,
                score,
                onset,
                end,
            } => UtteranceEvent::Scored {
                transcript,
                score,
                onset: onset + offset,
                end: end + offset,
            },
            UtteranceEvent::Discarded { onset, end, reason } => UtteranceEvent::Discarded {
                onset: onset + offset,
                end: end + offset,
                reason,
            },
        }),
        other => other,
    };
    session.advance(now)?;
    if let Input::Experimenter(command) = &input {
        return experimenter(session, *command, now);
    }
    let stage = session.stages[session.current].clone();
    match (stage, input) {
        (_, Input::Tick) => Ok(()),
        (Stage::Welcome, Input::Consent(true)) => session.complete_stage(now),
        (Stage::Welcome, Input::Consent(false)) => session.end(now, Outcome::ConsentDeclined),
        (Stage::Instructions(_), Input::Continue) => session.complete_stage(now),
        (Stage::Debrief, Input::Continue) => {
            let stage = session.current;
            session.log(now, Event::StageCompleted { stage })?;
            session.end(now, Outcome::Finished)
        }
        (
            Stage::Questionnaire {
                instrument,
                condition,
            },
            Input::Answers(answers),
        ) => match session.instruments[&instrument].score(&answers) {
            Ok(scores) => {
                session.log(
                    now,
                    Event::Questionnaire {
                        instrument,
                        condition,
                        answers,
                        scores,
                    },
                )?;
                session.complete_stage(now)
            }
            Err(e @ QuestionnaireError::Answers { .. }) => {
                let problems = e.to_string();
                session.log(
                    now,
                    Event::AnswersRejected {
                        instrument,
                        problems: problems.clone(),
                    },
                )?;
                session.problems = Some(problems);
                Ok(())
            }
            Err(e) => Err(e.into()),
        },
        (Stage::Training(block), Input::Key(key)) => {
            session.log(now, Event::Key { key: key.clone() })?;
            let c = block.condition();
            if c.spoken() {
                return session.ignore(
                    now,
                    format!("key {key}"),
                    "keys give no feedback in a spoken condition",
                );
            }
            let Some(&value) = session.protocol.keys.get(&key) else {
                return session.ignore(
                    now,
                    format!("key {key}"),
                    "not a feedback key in this protocol",
                );
            };
            session.feedback(now, FeedbackSource::Key, value, now, None)?;
            let pause = session.protocol.pauses.key_pause_seconds;
            if c.pauses() && pause > 0.0 {
                let until = now + pause;
                let t = session.training.as_mut().expect("training");
                t.halt = Some(Halt::Key { until });
                session.log(
                    now,
                    Event::Halted {
                        reason: "key-pause".into(),
                        until: Some(until),
                    },
                )?;
            }
            Ok(())
        }
        (Stage::Training(block), Input::Utterance(u)) => {
            let c = block.condition();
            match u {
                UtteranceEvent::SpeechStarted { onset } => {
                    session.log(now, Event::SpeechStarted { onset })?;
                    if c.spoken() && c.pauses() {
                        let t = session.training.as_mut().expect("training");
                        if t.halt.is_none() {
                            t.halt = Some(Halt::Speaking { since: onset });
                            session.log(
                                now,
                                Event::Halted {
                                    reason: "speaking".into(),
                                    until: None,
                                },
                            )?;
                        }
                    }
                    Ok(())
                }
                UtteranceEvent::Discarded { onset, end, reason } => {
                    session.log(now, Event::UtteranceDiscarded { onset, end, reason })?;
                    session.end_speaking_halt(now)?;
                    session.advance(now)
                }
                UtteranceEvent::Scored {
                    transcript,
                    score,
                    onset,
                    end,
                } => {
                    session.log(
                        now,
                        Event::UtteranceScored {
                            transcript: transcript.clone(),
                            score,
                            onset,
                            end,
                        },
                    )?;
                    if !c.spoken() {
                        return session.ignore(
                            now,
                            "utterance".into(),
                            "speech gives no feedback in a key condition",
                        );
                    }
                    if !score.is_finite() {
                        return session.ignore(
                            now,
                            "utterance".into(),
                            "the utterance's score is not a number",
                        );
                    }
                    let value = score.clamp(-2.0, 2.0);
                    session.last_utterance = Some((transcript.clone(), value));
                    session.feedback(
                        now,
                        FeedbackSource::Speech,
                        value,
                        onset,
                        Some(transcript),
                    )?;
                    session.end_speaking_halt(now)?;
                    session.advance(now)
                }
            }
        }
        (_, input) => {
            let what = match input {
                Input::Answers(_) => "answers".to_owned(),
                other => format!("{other:?}"),
            };
            session.ignore(now, what, "not used on this screen")
        }
    }
}

fn experimenter(
    session: &mut Session,
    command: ExperimenterCommand,
    now: f64,
) -> Result<(), StudyError> {
    session.log(
        now,
        Event::Experimenter {
            command: format!("{command:?}"),
        },
    )?;
    match command {
        ExperimenterCommand::Abort => session.end(now, Outcome::Aborted),
        ExperimenterCommand::Pause | ExperimenterCommand::Resume => {
            let pause = command == ExperimenterCommand::Pause;
            let Some(t) = session.training.as_mut() else {
                return Ok(());
            };
            if t.experimenter_paused == pause {
                return Ok(());
            }
            t.experimenter_paused = pause;
            if !pause {
                t.next_step_at = t.next_step_at.max(now);
            }
            let reason = "experimenter".to_owned();
            session.log(
                now,
                if pause {
                    Event::Halted {
                        reason,
                        until: None,
                    }
                } else {
                    Event::Continued { reason }
                },
            )?;
            session.advance(now)
        }
        ExperimenterCommand::SkipToQuestionnaire => {
            if session.training.is_some() {
                session.finish_training(now, "experimenter")
            } else {
                Ok(())
            }
        }
    }
}
