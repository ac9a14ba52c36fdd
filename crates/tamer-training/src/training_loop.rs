//! [`TrainingLoop`]: one block of training (practice or a condition), the same for the
//! study engine and the simulator.
//!
//! The loop owns the environment and the learner and decides everything that happens
//! between the participant's inputs: the agent steps at the protocol's rate on the
//! caller's clock, never inside a halt; Deep TAMER with pauses halts from a key press for
//! `key_pause_seconds`; language with pauses halts from the moment the speech onset is
//! reported until the utterance is scored or discarded; feedback reaches the learner at
//! the moment its input arrives (a key at its press, an utterance when it is scored,
//! credited from its onset); in a spoken block whose learner takes advice (the
//! `nlp-advice` condition's preset), a transcript that advises an action
//! ("go left", read with `tamer-advice`) reaches the learner as advice, and its score as
//! feedback only when it also judges ("no, go left"); the learner's replay counts every
//! step; the block ends when its budget is spent. The caller logs what [`TrainingLoop::take_events`] reports.
//!
//! Times in and out are the caller's (session) seconds. Inside, the loop counts whole
//! microseconds since the block's origin, so that two callers whose clocks differ only in
//! where the block started (a study session, the simulator) make bit-identical learner
//! calls.

use crate::evaluation::{Evaluation, evaluate};
use crate::seeds::BlockSeeds;
use crate::{Block, BlockInput, ExperimenterCommand, TrainingError, UtteranceEvent};
use std::collections::BTreeMap;
use tamer_advice::AdviceVocabulary;
use tamer_env::{EnvKind, Environment, Snapshot};
use tamer_learner::{AdviceEvent, FeedbackEvent, Learner, LearnerConfig};
use tamer_teacher::{DelayFit, Oracle, PracticeLog};

/// Whole microseconds of block time.
pub type Micros = i64;

/// Seconds as whole microseconds (rounded).
pub fn micros(seconds: f64) -> Micros {
    (seconds * 1e6).round() as Micros
}

/// Whole microseconds as seconds.
pub fn seconds(micros: Micros) -> f64 {
    micros as f64 / 1e6
}

/// When a block ends (the first limit reached ends it).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Budget {
    /// Training episodes.
    pub episodes: Option<u32>,
    /// Seconds of training (experimenter pauses excluded, feedback halts included).
    pub seconds: Option<f64>,
    /// Agent steps (a practice block counted in steps).
    pub steps: Option<u64>,
}

/// Why the agent is halted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HaltReason {
    /// Deep TAMER with pauses, after a key press.
    KeyPause,
    /// Language with pauses, while the participant speaks.
    Speaking,
    /// The experimenter paused the session.
    Experimenter,
}

impl HaltReason {
    /// The name logs and exports use.
    pub fn id(self) -> &'static str {
        match self {
            HaltReason::KeyPause => "key-pause",
            HaltReason::Speaking => "speaking",
            HaltReason::Experimenter => "experimenter",
        }
    }
}

/// Why a training block ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EndReason {
    /// The episode (or practice step) budget was spent.
    Episodes,
    /// The time budget was spent.
    Minutes,
    /// The experimenter skipped to the questionnaire.
    Experimenter,
}

impl EndReason {
    /// The name logs and exports use.
    pub fn id(self) -> &'static str {
        match self {
            EndReason::Episodes => "episodes",
            EndReason::Minutes => "minutes",
            EndReason::Experimenter => "experimenter",
        }
    }
}

/// A feedback halt in force, in the caller's seconds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Halt {
    /// Halted after a key press until `until`.
    Key {
        /// When stepping resumes.
        until: f64,
    },
    /// Halted since the speech onset was reported.
    Speaking {
        /// The onset.
        since: f64,
    },
}

/// What happened inside the loop, in order, for the caller's log.
#[derive(Clone, Debug, PartialEq)]
pub enum LoopEvent {
    /// The agent took a step, shown at `time`.
    Step {
        /// When the step was shown.
        time: f64,
        /// Episode of the block (0-based).
        episode: u32,
        /// Step within the episode, after this one.
        step: u32,
        /// The observation the action was chosen in.
        observation: Vec<f64>,
        /// The action taken.
        action: usize,
        /// The step's reward.
        reward: f64,
        /// Whether the episode ended with it.
        done: bool,
    },
    /// An episode ended (right after its last step).
    EpisodeEnded {
        /// When.
        time: f64,
        /// Its index in the block.
        episode: u32,
        /// Its return.
        episode_return: f64,
        /// Its length in steps.
        steps: u32,
        /// Training seconds counted so far.
        training_seconds: f64,
    },
    /// The agent halted.
    Halted {
        /// When.
        time: f64,
        /// Why.
        reason: HaltReason,
        /// When it resumes by itself, if it does.
        until: Option<f64>,
    },
    /// The agent continues after a halt.
    Continued {
        /// When.
        time: f64,
        /// The halt that ended.
        reason: HaltReason,
    },
    /// Feedback reached the learner.
    Feedback {
        /// When it was given to the learner.
        time: f64,
        /// Its value.
        value: f64,
        /// The time it is credited from (a key's press, an utterance's onset).
        feedback_time: f64,
        /// Agent steps of the block before it.
        step: u64,
        /// State-action pairs it was credited to.
        credited_pairs: usize,
    },
    /// Spoken advice reached the learner (a condition that takes advice).
    Advice {
        /// When it was given to the learner.
        time: f64,
        /// The advised action.
        action: usize,
        /// Its name in the environment, e.g. `push_left`.
        action_name: String,
        /// The time it is credited from (the utterance's onset).
        advice_time: f64,
        /// Agent steps of the block before it.
        step: u64,
        /// States it was credited to.
        credited_pairs: usize,
        /// Whether the utterance also judged, so that its score reached the learner too.
        judged: bool,
    },
}

/// A step the participant saw: the input of a simulated teacher.
#[derive(Clone, Debug, PartialEq)]
pub struct ShownStep {
    /// Block time it was shown at.
    pub time: Micros,
    /// The observation the action was chosen in.
    pub observation: Vec<f64>,
    /// The action taken.
    pub action: usize,
}

/// One logged call into the learner, replayed to restore a block after a crash.
#[derive(Clone, Debug, PartialEq)]
pub enum RestoredInput {
    /// A step, at its logged (caller's) time.
    Step {
        /// When it was shown.
        time: f64,
        /// The observation.
        observation: Vec<f64>,
        /// The action taken.
        action: usize,
        /// Whether it was its episode's first step (the learner's credit history restarts).
        starts_episode: bool,
    },
    /// A feedback event, at its logged times.
    Feedback(FeedbackEvent),
    /// Advice, at its logged times.
    Advice(AdviceEvent),
}

/// What restoring replayed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RestoreReport {
    /// Steps replayed into the learner.
    pub steps: u64,
    /// Feedback events replayed.
    pub feedback: u64,
    /// Steps whose logged action differs from what the restored learner would choose.
    pub mismatched_actions: u64,
}

/// Everything a block needs.
pub struct BlockSetup {
    /// The block.
    pub block: Block,
    /// The learner it trains (a condition's fitted credit already applied).
    pub learner: LearnerConfig,
    /// The environment it trains on.
    pub env: Box<dyn Environment>,
    /// A second environment for greedy evaluation.
    pub eval_env: Box<dyn Environment>,
    /// The block's seeds.
    pub seeds: BlockSeeds,
    /// Seconds between agent steps (1 / the protocol's step rate).
    pub step_seconds: f64,
    /// Seconds the agent halts after a key press, in Deep TAMER with pauses.
    pub key_pause_seconds: f64,
    /// When the block ends.
    pub budget: Budget,
    /// Feedback keys by name, and the value each gives.
    pub keys: BTreeMap<String, f64>,
}

/// What [`TrainingLoop::apply`] did with an input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Applied {
    /// The input acted on the block.
    Taken,
    /// The input means nothing in this block; the reason is for the log.
    Ignored(&'static str),
}

/// One block of training; see the module doc.
pub struct TrainingLoop {
    block: Block,
    env: Box<dyn Environment>,
    eval_env: Box<dyn Environment>,
    learner: Learner,
    seeds: BlockSeeds,
    step_interval: Micros,
    key_pause: Micros,
    budget: Budget,
    keys: BTreeMap<String, f64>,
    /// Whether [`LoopEvent`]s are kept for [`TrainingLoop::take_events`].
    recording: bool,
    /// The caller's time of block time 0.
    origin: f64,
    next_step_at: Micros,
    /// Training time counted (experimenter pauses excluded) and up to when.
    active: Micros,
    counted_until: Micros,
    halt: Option<(HaltReason, Micros)>,
    experimenter_paused: bool,
    episode: u32,
    episode_return: f64,
    last_return: Option<f64>,
    steps: u64,
    practice: Option<PracticeLog>,
    ended: Option<EndReason>,
    events: Vec<LoopEvent>,
    shown: Option<Vec<ShownStep>>,
    /// What the environment's actions are called in speech, in a condition that takes
    /// advice.
    advice: Option<AdviceVocabulary>,
}

impl TrainingLoop {
    /// Starts a block at the caller's time `origin`: the first step is shown then.
    pub fn new(setup: BlockSetup, origin: f64) -> Result<Self, TrainingError> {
        let BlockSetup {
            block,
            learner,
            mut env,
            eval_env,
            seeds,
            step_seconds,
            key_pause_seconds,
            budget,
            keys,
        } = setup;
        let advice = match block.condition().spoken() && learner.advice.enabled {
            true => Some(AdviceVocabulary::builtin(env.spec().id.parse::<EnvKind>()?)),
            false => None,
        };
        let learner = Learner::new(learner, env.spec(), seeds.learner())?;
        env.reset(seeds.episode(0), None)?;
        Ok(Self {
            practice: matches!(block, Block::Practice(_)).then(PracticeLog::default),
            block,
            env,
            eval_env,
            learner,
            seeds,
            step_interval: micros(step_seconds),
            key_pause: micros(key_pause_seconds),
            budget,
            keys,
            recording: true,
            origin,
            next_step_at: 0,
            active: 0,
            counted_until: 0,
            halt: None,
            experimenter_paused: false,
            episode: 0,
            episode_return: 0.0,
            last_return: None,
            steps: 0,
            ended: None,
            events: Vec::new(),
            shown: None,
            advice,
        })
    }

    /// Replays a crashed attempt's logged steps and feedback into the learner, then
    /// continues after `episodes` completed episodes with `training_seconds` counted.
    pub fn restore(
        &mut self,
        inputs: &[RestoredInput],
        episodes: u32,
        training_seconds: f64,
    ) -> Result<RestoreReport, TrainingError> {
        let mut report = RestoreReport {
            steps: 0,
            feedback: 0,
            mismatched_actions: 0,
        };
        for input in inputs {
            match input {
                RestoredInput::Step {
                    time,
                    observation,
                    action,
                    starts_episode,
                } => {
                    let t = seconds(self.block_time(*time));
                    if *starts_episode {
                        self.learner.start_episode()?;
                    }
                    if let Some(log) = self.practice.as_mut() {
                        log.record_step(t, observation, *action);
                    }
                    let chosen = self.learner.act(observation)?;
                    report.mismatched_actions += u64::from(chosen != *action);
                    self.learner.record_step(observation, *action, t)?;
                    self.learner.on_env_step()?;
                    report.steps += 1;
                }
                RestoredInput::Feedback(event) => {
                    let event = FeedbackEvent {
                        value: event.value,
                        time: seconds(self.block_time(event.time)),
                    };
                    if let Some(log) = self.practice.as_mut() {
                        log.record_feedback(event);
                    }
                    self.learner.give_feedback(event)?;
                    report.feedback += 1;
                }
                RestoredInput::Advice(advice) => {
                    self.learner.give_advice(AdviceEvent {
                        action: advice.action,
                        time: seconds(self.block_time(advice.time)),
                    })?;
                    report.feedback += 1;
                }
            }
        }
        self.steps = report.steps;
        self.episode = episodes;
        self.active = micros(training_seconds);
        self.env.reset(self.seeds.episode(episodes), None)?;
        Ok(report)
    }

    /// Keeps every step for [`TrainingLoop::take_shown_steps`] (for a simulated teacher).
    pub fn watch_steps(&mut self) {
        self.shown.get_or_insert_with(Vec::new);
    }

    /// The steps shown since the last call (empty unless watching).
    pub fn take_shown_steps(&mut self) -> Vec<ShownStep> {
        self.shown.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// Stops keeping [`LoopEvent`]s (a caller that logs nothing).
    pub fn stop_recording(&mut self) {
        self.recording = false;
        self.events.clear();
    }

    fn record(&mut self, event: LoopEvent) {
        if self.recording {
            self.events.push(event);
        }
    }

    /// What happened since the last call, in order.
    pub fn take_events(&mut self) -> Vec<LoopEvent> {
        std::mem::take(&mut self.events)
    }

    /// The block.
    pub fn block(&self) -> Block {
        self.block
    }

    /// Whether spoken advice reaches the learner: a spoken block whose learner has
    /// `advice.enabled` (the `nlp-advice` preset).
    pub fn takes_advice(&self) -> bool {
        self.advice.is_some()
    }

    /// The learner.
    pub fn learner(&self) -> &Learner {
        &self.learner
    }

    /// Completed episodes of the block.
    pub fn episode(&self) -> u32 {
        self.episode
    }

    /// Agent steps taken in the block.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Why the block ended, once it has.
    pub fn ended(&self) -> Option<EndReason> {
        self.ended
    }

    /// What to draw of the environment.
    pub fn snapshot(&self) -> Snapshot {
        self.env.snapshot()
    }

    /// The feedback halt in force, if any.
    pub fn halt(&self) -> Option<Halt> {
        self.halt.map(|(reason, at)| match reason {
            HaltReason::KeyPause => Halt::Key {
                until: self.caller_time(at),
            },
            _ => Halt::Speaking {
                since: self.caller_time(at),
            },
        })
    }

    /// Whether the experimenter has paused the block.
    pub fn experimenter_paused(&self) -> bool {
        self.experimenter_paused
    }

    /// Training seconds counted by the caller's time `now` (experimenter pauses excluded).
    pub fn training_seconds(&self, now: f64) -> f64 {
        let pending = if self.experimenter_paused {
            0
        } else {
            (self.block_time(now) - self.counted_until).max(0)
        };
        seconds(self.active + pending)
    }

    /// The return of the last completed episode.
    pub fn last_return(&self) -> Option<f64> {
        self.last_return
    }

    /// Training seconds counted up to the last time the loop was advanced to.
    pub fn counted_seconds(&self) -> f64 {
        seconds(self.active)
    }

    /// The earliest block time at which [`TrainingLoop::advance`] would do something by
    /// itself: the next step, the end of a key halt, or the end of the time budget. `None`
    /// while it waits for an input (speaking, paused by the experimenter) or has ended.
    pub fn next_wakeup(&self) -> Option<Micros> {
        if self.ended.is_some() || self.experimenter_paused {
            return None;
        }
        let deadline = self
            .budget
            .seconds
            .map(|s| self.counted_until + (micros(s) - self.active).max(0));
        let own = match self.halt {
            Some((HaltReason::KeyPause, until)) => Some(until.max(self.counted_until)),
            Some(_) => None,
            None => Some(self.next_step_at.max(self.counted_until)),
        };
        match (own, deadline) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Block time of the caller's time `t`.
    pub fn block_time(&self, t: f64) -> Micros {
        micros(t - self.origin)
    }

    /// The caller's time of block time `t`.
    pub fn caller_time(&self, t: Micros) -> f64 {
        self.origin + seconds(t)
    }

    /// Steps the environment up to the caller's time `now` at the step rate, honouring
    /// halts; returns why the block ended when its budget is spent (it then takes no more
    /// steps).
    pub fn advance(&mut self, now: f64) -> Result<Option<EndReason>, TrainingError> {
        if let Some(reason) = self.ended {
            return Ok(Some(reason));
        }
        let now = self.block_time(now);
        loop {
            if !self.experimenter_paused {
                self.active += (now - self.counted_until).max(0);
            }
            self.counted_until = self.counted_until.max(now);
            if let Some((HaltReason::KeyPause, until)) = self.halt
                && until <= now
            {
                self.halt = None;
                self.next_step_at = self.next_step_at.max(until);
                self.record(LoopEvent::Continued {
                    time: self.caller_time(until),
                    reason: HaltReason::KeyPause,
                });
                continue;
            }
            let spent_episodes = self.budget.episodes.is_some_and(|e| self.episode >= e)
                || self.budget.steps.is_some_and(|s| self.steps >= s);
            let reason = if spent_episodes {
                Some(EndReason::Episodes)
            } else if self
                .budget
                .seconds
                .is_some_and(|s| self.active >= micros(s))
            {
                Some(EndReason::Minutes)
            } else {
                None
            };
            if let Some(reason) = reason {
                self.ended = Some(reason);
                return Ok(Some(reason));
            }
            if self.halt.is_some() || self.experimenter_paused || self.next_step_at > now {
                return Ok(None);
            }
            let at = self.next_step_at;
            self.env_step(at)?;
            self.next_step_at = at + self.step_interval;
        }
    }

    /// Ends the block now (the experimenter skipped ahead).
    fn end(&mut self) {
        self.ended.get_or_insert(EndReason::Experimenter);
    }

    /// One agent step shown at block time `at`.
    fn env_step(&mut self, at: Micros) -> Result<(), TrainingError> {
        let obs = self.env.observation();
        if self.env.elapsed_steps() == 0 {
            self.learner.start_episode()?;
        }
        let action = self.learner.act(obs.as_slice())?;
        self.learner
            .record_step(obs.as_slice(), action, seconds(at))?;
        let result = self.env.step(action)?;
        self.learner.on_env_step()?;
        self.steps += 1;
        self.episode_return += result.reward;
        if let Some(log) = self.practice.as_mut() {
            log.record_step(seconds(at), obs.as_slice(), action);
        }
        if let Some(shown) = self.shown.as_mut() {
            shown.push(ShownStep {
                time: at,
                observation: obs.as_slice().to_vec(),
                action,
            });
        }
        let time = self.caller_time(at);
        let done = result.done();
        let step = self.env.elapsed_steps();
        self.record(LoopEvent::Step {
            time,
            episode: self.episode,
            step,
            observation: obs.as_slice().to_vec(),
            action,
            reward: result.reward,
            done,
        });
        if done {
            self.record(LoopEvent::EpisodeEnded {
                time,
                episode: self.episode,
                episode_return: self.episode_return,
                steps: step,
                training_seconds: seconds(self.active),
            });
            self.episode += 1;
            self.last_return = Some(self.episode_return);
            self.episode_return = 0.0;
            self.env.reset(self.seeds.episode(self.episode), None)?;
        }
        Ok(())
    }

    /// Gives the learner feedback `value` credited from the caller's time `credited_from`.
    fn feedback(&mut self, now: f64, value: f64, credited_from: f64) -> Result<(), TrainingError> {
        let event = FeedbackEvent {
            value,
            time: seconds(self.block_time(credited_from)),
        };
        let report = self.learner.give_feedback(event)?;
        if let Some(log) = self.practice.as_mut() {
            log.record_feedback(event);
        }
        self.record(LoopEvent::Feedback {
            time: now,
            value,
            feedback_time: credited_from,
            step: self.steps,
            credited_pairs: report.credited_pairs,
        });
        Ok(())
    }

    /// Gives the learner spoken advice credited from the caller's time `credited_from`.
    fn advise(
        &mut self,
        now: f64,
        advice: tamer_advice::Advice,
        credited_from: f64,
    ) -> Result<(), TrainingError> {
        let report = self.learner.give_advice(AdviceEvent {
            action: advice.action,
            time: seconds(self.block_time(credited_from)),
        })?;
        let action_name = (self.advice.as_ref())
            .map_or("", |v| v.action_name(advice.action))
            .to_owned();
        self.record(LoopEvent::Advice {
            time: now,
            action: advice.action,
            action_name,
            advice_time: credited_from,
            step: self.steps,
            credited_pairs: report.credited_pairs,
            judged: advice.judges,
        });
        Ok(())
    }

    /// A feedback key worth `value` pressed at the caller's time `now`; in Deep TAMER with
    /// pauses the agent then halts for the protocol's key pause.
    fn key(&mut self, now: f64, value: f64) -> Result<(), TrainingError> {
        self.feedback(now, value, now)?;
        if self.block.condition().pauses() && self.key_pause > 0 {
            let until = self.block_time(now) + self.key_pause;
            self.halt = Some((HaltReason::KeyPause, until));
            self.record(LoopEvent::Halted {
                time: now,
                reason: HaltReason::KeyPause,
                until: Some(self.caller_time(until)),
            });
        }
        Ok(())
    }

    /// The speech onset `onset` was reported at `now`: language with pauses halts (unless
    /// already halted).
    fn speech_started(&mut self, now: f64, onset: f64) {
        let c = self.block.condition();
        if c.spoken() && c.pauses() && self.halt.is_none() {
            self.halt = Some((HaltReason::Speaking, self.block_time(onset)));
            self.record(LoopEvent::Halted {
                time: now,
                reason: HaltReason::Speaking,
                until: None,
            });
        }
    }

    fn end_speaking_halt(&mut self, now: f64) {
        if matches!(self.halt, Some((HaltReason::Speaking, _))) {
            self.halt = None;
            self.next_step_at = self.next_step_at.max(self.block_time(now));
            self.record(LoopEvent::Continued {
                time: now,
                reason: HaltReason::Speaking,
            });
        }
    }

    /// The experimenter pauses (`true`) or resumes the block at `now`; false when that
    /// changed nothing.
    fn set_experimenter_paused(&mut self, now: f64, paused: bool) -> bool {
        if self.experimenter_paused == paused {
            return false;
        }
        self.experimenter_paused = paused;
        if !paused {
            self.next_step_at = self.next_step_at.max(self.block_time(now));
        }
        self.record(if paused {
            LoopEvent::Halted {
                time: now,
                reason: HaltReason::Experimenter,
                until: None,
            }
        } else {
            LoopEvent::Continued {
                time: now,
                reason: HaltReason::Experimenter,
            }
        });
        true
    }

    /// Applies one input at the caller's time `now`, after [`TrainingLoop::advance`] has
    /// brought the block up to `now`. An utterance that ends a speaking halt, and an
    /// experimenter's resume, let the agent step again at once.
    pub fn apply(&mut self, now: f64, input: BlockInput) -> Result<Applied, TrainingError> {
        let c = self.block.condition();
        match input {
            BlockInput::Key(name) => {
                if c.spoken() {
                    return Ok(Applied::Ignored(
                        "keys give no feedback in a spoken condition",
                    ));
                }
                let Some(&value) = self.keys.get(&name) else {
                    return Ok(Applied::Ignored("not a feedback key in this protocol"));
                };
                self.key(now, value)?;
            }
            BlockInput::Utterance(UtteranceEvent::SpeechStarted { onset }) => {
                self.speech_started(now, onset);
            }
            BlockInput::Utterance(UtteranceEvent::Discarded { .. }) => {
                self.end_speaking_halt(now);
                self.advance(now)?;
            }
            BlockInput::Utterance(UtteranceEvent::Scored {
                score,
                onset,
                transcript,
                ..
            }) => {
                if !c.spoken() {
                    return Ok(Applied::Ignored(
                        "speech gives no feedback in a key condition",
                    ));
                }
                let advice = self.advice.as_ref().and_then(|v| v.parse(&transcript));
                if let Some(advice) = advice {
                    self.advise(now, advice, onset)?;
                    if !advice.judges {
                        self.end_speaking_halt(now);
                        self.advance(now)?;
                        return Ok(Applied::Taken);
                    }
                }
                if !score.is_finite() {
                    self.end_speaking_halt(now);
                    self.advance(now)?;
                    return Ok(Applied::Ignored("the utterance's score is not a number"));
                }
                self.feedback(now, score.clamp(-2.0, 2.0), onset)?;
                self.end_speaking_halt(now);
                self.advance(now)?;
            }
            BlockInput::Experimenter(command) => match command {
                ExperimenterCommand::Pause | ExperimenterCommand::Resume => {
                    if self.set_experimenter_paused(now, command == ExperimenterCommand::Pause) {
                        self.advance(now)?;
                    }
                }
                ExperimenterCommand::SkipToQuestionnaire => self.end(),
                ExperimenterCommand::Abort => {}
            },
        }
        Ok(Applied::Taken)
    }

    /// Greedy episodes from the fixed evaluation starts (the paper's agent score).
    pub fn evaluate(&mut self, runs: u32) -> Result<Evaluation, TrainingError> {
        evaluate(self.eval_env.as_mut(), &self.learner, runs)
    }

    /// The participant's reaction delay from a practice block (None: not practice, or
    /// too little feedback to measure it).
    pub fn practice_fit(&self, oracle: &dyn Oracle) -> Option<DelayFit> {
        self.practice.as_ref().and_then(|log| log.fit(oracle))
    }

    /// Feedback events a practice block recorded (0 for a condition).
    pub fn practice_feedback_events(&self) -> usize {
        self.practice
            .as_ref()
            .map_or(0, PracticeLog::feedback_events)
    }
}
