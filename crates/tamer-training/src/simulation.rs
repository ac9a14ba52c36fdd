//! A simulated seed: exactly what a study block does with a simulated person in the
//! chair, at full speed on a virtual clock.
//!
//! Practice comes first when the learner's credit is fitted to the teacher: a practice
//! block on the practice condition's learner, from which the teacher's reaction delay is
//! measured; then the condition's block, credit centred on that delay; then the greedy
//! evaluation. Both blocks are [`TrainingLoop`]s driven through [`sit`], the same loop and
//! the same seeds ([`RunSeeds`]) as a study participant with the seed's number.

use crate::chair::{Chair, sit};
use crate::participant::{SimulatedOccupant, SimulatedParticipant, SpeechSeam, Voice};
use crate::seeds::RunSeeds;
use crate::training_loop::{BlockSetup, Budget, LoopEvent, Micros, ShownStep, TrainingLoop};
use crate::{Block, BlockInput, Evaluation, TrainingError};
use std::collections::BTreeMap;
use std::sync::Arc;
use tamer_env::{Domain, EnvKind};
use tamer_learner::config::CreditWindow;
use tamer_learner::{Condition, LearnerConfig};
use tamer_teacher::{DelayFit, Oracle, PersonModel};

/// Seconds per step at the pace a person watches `env` at: MountainCar at 10 steps/s (the
/// car's pushes last many steps), the arm at 4 (each move is its own verdict, and a
/// person needs its quarter second to see it). The shipped protocols use the same paces.
pub fn teaching_step_seconds(env: EnvKind) -> f64 {
    match env {
        EnvKind::MountainCar => 0.1,
        EnvKind::Reach => 0.25,
    }
}

/// The feedback keys of the shipped protocols.
pub fn default_keys() -> BTreeMap<String, f64> {
    [
        ("ArrowUp", 1.0),
        ("ArrowDown", -1.0),
        ("PageUp", 2.0),
        ("PageDown", -2.0),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// What one simulated seed does: a study block's settings and a simulated person.
#[derive(Clone, Debug)]
pub struct SimulationConfig {
    /// The environment and its parameters.
    pub domain: Domain,
    /// The block's condition: its channel (keys or speech) and whether it pauses.
    pub condition: Condition,
    /// The learner it trains.
    pub learner: LearnerConfig,
    /// The simulated person.
    pub person: PersonModel,
    /// How the person speaks in a spoken condition.
    pub voice: Voice,
    /// The protocol's seed, mixed with the seed number as the study mixes it with the
    /// participant number.
    pub protocol_seed: u64,
    /// The practice block: its condition and learner, and episodes (run only when the
    /// learner's credit is fitted to the teacher).
    pub practice: Option<(Condition, LearnerConfig, u32)>,
    /// When training ends.
    pub train: Budget,
    /// Greedy evaluation episodes at the end (100: Gym's "solved" test; the study's 20
    /// are the first 20 of them).
    pub eval_episodes: u32,
    /// Greedy episodes after each training episode for the learning curve (0: none).
    pub curve_episodes: u32,
    /// Seconds per environment step.
    pub step_seconds: f64,
    /// Seconds the agent halts after a key press in Deep TAMER with pauses.
    pub key_pause_seconds: f64,
    /// The feedback keys.
    pub keys: BTreeMap<String, f64>,
    /// Keep every step and feedback event in [`SeedResult::trace`] (the equivalence test).
    pub trace: bool,
}

impl SimulationConfig {
    /// `condition`'s preset learner on `env`, taught by `person` at the shipped protocols'
    /// pace, keys and pauses, with their 10 practice episodes on the deep-tamer practice
    /// preset ([`Condition::practice_preset`]), 20
    /// training episodes and 100 evaluation episodes.
    pub fn preset(env: EnvKind, condition: Condition, person: PersonModel) -> Self {
        Self {
            domain: Domain::default_for(env),
            condition,
            learner: condition.learner_preset(env),
            person,
            voice: Voice {
                bank: tamer_teacher::PhraseBank::builtin(),
                seconds_per_word: 0.35,
                min_gap_seconds: 0.0,
                advice: None,
            },
            protocol_seed: 0,
            practice: Some((
                Condition::DeepTamer,
                Condition::DeepTamer.practice_preset(env),
                10,
            )),
            train: Budget {
                episodes: Some(20),
                ..Budget::default()
            },
            eval_episodes: 100,
            curve_episodes: 0,
            step_seconds: teaching_step_seconds(env),
            key_pause_seconds: 2.0,
            keys: default_keys(),
            trace: false,
        }
    }
}

/// One point of the learning curve, after a training episode.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CurvePoint {
    /// Training episodes done.
    pub episode: u32,
    /// Feedback events so far.
    pub feedback_events: u64,
    /// The episode's return.
    pub train_return: f64,
    /// Mean greedy return over `curve_episodes` fixed starts (None if 0).
    pub eval_mean_return: Option<f64>,
    /// Whether those episodes meet the task's solved line (None if `curve_episodes` is 0).
    #[serde(default)]
    pub solved: Option<bool>,
}

impl SeedResult {
    /// Feedback events the learner had received when the learning curve first met the
    /// solved line: how many verdicts teaching took (None: never on the curve, or no
    /// curve).
    pub fn events_to_first_solve(&self) -> Option<u64> {
        self.curve
            .iter()
            .find(|p| p.solved == Some(true))
            .map(|p| p.feedback_events)
    }
}

/// The result of one seed.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SeedResult {
    /// The seed.
    pub seed: u64,
    /// The teacher's reaction delay measured in practice (None: not fitted, or too few
    /// practice events, in which case training used the configured window).
    pub fitted_delay: Option<DelayFit>,
    /// The `time` credit window training used, `[min_delay, max_delay]` seconds (None:
    /// a `steps` window).
    pub credit_window: Option<[f64; 2]>,
    /// Feedback events the learner received in training (advice included).
    pub feedback_events: u64,
    /// Of which spoken advice.
    #[serde(default)]
    pub advice_events: u64,
    /// Gradient updates in training.
    pub training_steps: u64,
    /// Seconds the training block took on the virtual clock, halts included: how long
    /// the condition would keep a participant at the simulated pace.
    pub training_seconds: f64,
    /// The final greedy evaluation.
    pub eval: Evaluation,
    /// MountainCar: mean return >= -110 over the evaluation; arm: success rate >= 90%.
    pub solved: bool,
    /// The learning curve.
    pub curve: Vec<CurvePoint>,
    /// Every step and feedback event of training, when asked for.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trace: Vec<TraceEvent>,
}

/// A step or a feedback event of training, for comparing runs.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TraceEvent {
    /// A step: block time (µs), episode and action.
    Step {
        /// Block time, microseconds.
        time: Micros,
        /// Episode.
        episode: u32,
        /// Action.
        action: usize,
    },
    /// Feedback reaching the learner.
    Feedback {
        /// Block time it arrived, microseconds.
        time: Micros,
        /// Its value.
        value: f64,
        /// Block time it is credited from, microseconds.
        credited_from: Micros,
        /// Pairs credited.
        credited_pairs: usize,
    },
    /// Advice reaching the learner.
    Advice {
        /// Block time it arrived, microseconds.
        time: Micros,
        /// The advised action.
        action: usize,
        /// Block time it is credited from, microseconds.
        credited_from: Micros,
        /// States credited.
        credited_pairs: usize,
    },
}

impl TraceEvent {
    /// The trace entry of a loop event, if it is a step, feedback or advice.
    pub fn of(event: &LoopEvent, block: &TrainingLoop) -> Option<Self> {
        match event {
            LoopEvent::Step {
                time,
                episode,
                action,
                ..
            } => Some(TraceEvent::Step {
                time: block.block_time(*time),
                episode: *episode,
                action: *action,
            }),
            LoopEvent::Feedback {
                time,
                value,
                feedback_time,
                credited_pairs,
                ..
            } => Some(TraceEvent::Feedback {
                time: block.block_time(*time),
                value: *value,
                credited_from: block.block_time(*feedback_time),
                credited_pairs: *credited_pairs,
            }),
            LoopEvent::Advice {
                time,
                action,
                advice_time,
                credited_pairs,
                ..
            } => Some(TraceEvent::Advice {
                time: block.block_time(*time),
                action: *action,
                credited_from: block.block_time(*advice_time),
                credited_pairs: *credited_pairs,
            }),
            _ => None,
        }
    }
}

/// The condition a block runs under for `condition` with feedback by keys (`spoken`
/// false) or speech: the channel decides which, the pauses stay, and so does advice when
/// the channel is speech.
pub fn channel_condition(condition: Condition, spoken: bool) -> Condition {
    if spoken && condition == Condition::NlpAdvice {
        return condition;
    }
    match (spoken, condition.pauses()) {
        (false, false) => Condition::DeepTamer,
        (false, true) => Condition::DeepTamerPauses,
        (true, false) => Condition::Nlp,
        (true, true) => Condition::NlpPauses,
    }
}

/// A training block for `block` under `config`.
fn block_loop(
    config: &SimulationConfig,
    run: RunSeeds,
    block: Block,
    learner: LearnerConfig,
    budget: Budget,
) -> Result<TrainingLoop, TrainingError> {
    let setup = BlockSetup {
        block,
        learner,
        env: config.domain.make()?,
        eval_env: config.domain.make()?,
        seeds: run.block(block),
        step_seconds: config.step_seconds,
        key_pause_seconds: config.key_pause_seconds,
        budget,
        keys: config.keys.clone(),
    };
    let mut training = TrainingLoop::new(setup, 0.0)?;
    training.watch_steps();
    if !config.trace {
        training.stop_recording();
    }
    Ok(training)
}

/// Makes a block's speech path (called only for spoken blocks).
pub type SeamFactory<'a> = dyn FnMut() -> Result<Box<dyn SpeechSeam + Send>, String> + 'a;

/// A seam for blocks that take no speech.
struct Silent;

impl SpeechSeam for Silent {
    fn speak(&mut self, _: &tamer_teacher::Utterance, _: i8) -> Result<crate::Spoken, String> {
        Err("a key condition has no speech path".into())
    }
}

/// The simulated person for `block`, seeded as the study seeds a script's teacher.
fn occupant(
    config: &SimulationConfig,
    oracle: &Arc<dyn Oracle>,
    run: RunSeeds,
    block: Block,
    seam: &mut SeamFactory<'_>,
) -> Result<SimulatedOccupant, TrainingError> {
    let spoken = block.condition().spoken();
    let seam = if spoken {
        seam().map_err(TrainingError::Teacher)?
    } else {
        Box::new(Silent)
    };
    let learner = match block {
        Block::Practice(_) => config.practice.as_ref().map(|(_, l, _)| l),
        Block::Condition(_) => Some(&config.learner),
    };
    let advises = learner.is_some_and(|l| l.advice.enabled);
    let voice = spoken.then(|| match advises {
        true => config.voice.clone().advising(config.domain.kind()),
        false => config.voice.clone(),
    });
    let participant = SimulatedParticipant::new(
        oracle.clone(),
        config.person.clone(),
        run.block(block).teacher(0),
        &config.keys,
        voice,
    )
    .map_err(TrainingError::Teacher)?;
    Ok(SimulatedOccupant::new(participant, seam))
}

/// A block that also evaluates after each training episode and keeps the trace.
struct SimulatedBlock<'a> {
    training: TrainingLoop,
    env: EnvKind,
    /// The task's solved line (MountainCar's mean return).
    solved_line: Option<f64>,
    curve_episodes: u32,
    curve: Vec<CurvePoint>,
    trace: Vec<TraceEvent>,
    advice_events: u64,
    on_episode: &'a mut dyn FnMut(),
}

impl SimulatedBlock<'_> {
    /// Takes the loop's events: episode ends make curve points.
    fn collect(&mut self) -> Result<(), TrainingError> {
        for event in self.training.take_events() {
            self.advice_events += u64::from(matches!(event, LoopEvent::Advice { .. }));
            if let Some(t) = TraceEvent::of(&event, &self.training) {
                self.trace.push(t);
            }
        }
        while self.curve.len() < self.training.episode() as usize {
            let eval = if self.curve_episodes > 0 {
                Some(self.training.evaluate(self.curve_episodes)?)
            } else {
                None
            };
            self.curve.push(CurvePoint {
                episode: self.curve.len() as u32 + 1,
                feedback_events: self.training.learner().feedback_events(),
                train_return: self.training.last_return().unwrap_or(0.0),
                eval_mean_return: eval.as_ref().map(|e| e.mean_return),
                solved: eval.map(|e| e.solved(self.env, self.solved_line)),
            });
            (self.on_episode)();
        }
        Ok(())
    }
}

impl Chair for SimulatedBlock<'_> {
    type Error = TrainingError;

    fn next_wakeup(&self) -> Option<Micros> {
        self.training.next_wakeup()
    }

    fn advance(&mut self, at: Micros) -> Result<(), TrainingError> {
        Chair::advance(&mut self.training, at)?;
        self.collect()
    }

    fn input(&mut self, at: Micros, input: BlockInput) -> Result<(), TrainingError> {
        Chair::input(&mut self.training, at, input)?;
        self.collect()
    }

    fn take_shown_steps(&mut self) -> Vec<ShownStep> {
        self.training.take_shown_steps()
    }

    fn in_block(&self) -> bool {
        self.training.in_block()
    }
}

/// Trains one learner with one simulated person and evaluates it. `seam` makes each
/// block's speech path; `on_episode` is called after every training episode (for a
/// progress bar).
pub fn run_seed(
    config: &SimulationConfig,
    oracle: Arc<dyn Oracle>,
    seed: u64,
    seam: &mut SeamFactory<'_>,
    on_episode: &mut dyn FnMut(),
) -> Result<SeedResult, TrainingError> {
    let run = RunSeeds::new(config.protocol_seed, seed);
    let mut learner = config.learner.clone();
    let fitted_delay = match &config.practice {
        Some((condition, practice_learner, episodes))
            if learner.credit.fit_to_teacher && *episodes > 0 =>
        {
            let block = Block::Practice(*condition);
            let budget = Budget {
                episodes: Some(*episodes),
                ..Budget::default()
            };
            let mut practice = block_loop(config, run, block, practice_learner.clone(), budget)?;
            practice.stop_recording();
            let mut person = occupant(config, &oracle, run, block, seam)?;
            sit(&mut practice, &mut person)?;
            practice.practice_fit(oracle.as_ref())
        }
        _ => None,
    };
    if let Some(fit) = &fitted_delay {
        learner.credit = learner.credit.fitted_to(fit.delay);
    }
    let credit = &learner.credit;
    let credit_window =
        (credit.window == CreditWindow::Time).then_some([credit.min_delay, credit.max_delay]);
    let block = Block::Condition(config.condition);
    let training = block_loop(config, run, block, learner, config.train)?;
    let line = config.domain.make()?.spec().solved_mean_return;
    let mut chair = SimulatedBlock {
        training,
        env: config.domain.kind(),
        solved_line: line,
        curve_episodes: config.curve_episodes,
        curve: Vec::new(),
        trace: Vec::new(),
        advice_events: 0,
        on_episode,
    };
    let mut person = occupant(config, &oracle, run, block, seam)?;
    sit(&mut chair, &mut person)?;
    let SimulatedBlock {
        mut training,
        curve,
        trace,
        advice_events,
        ..
    } = chair;
    let training_seconds = training.counted_seconds();
    let eval = training.evaluate(config.eval_episodes)?;
    let solved = eval.solved(config.domain.kind(), line);
    Ok(SeedResult {
        seed,
        fitted_delay,
        credit_window,
        feedback_events: training.learner().feedback_events(),
        advice_events,
        training_steps: training.learner().training_steps(),
        training_seconds,
        eval,
        solved,
        curve,
        trace,
    })
}
