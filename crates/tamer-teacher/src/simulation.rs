//! Training a learner with a simulated teacher on a virtual clock, then evaluating it.
//!
//! Each step: the learner picks an action, the step is recorded and shown to the teacher
//! at the clock's time, the environment steps, the clock advances by `step_seconds`, the
//! feedback whose (delayed) time has come is delivered, and the learner counts the step
//! for its replay schedule. Nothing waits on the wall clock, so it runs at full speed.

use crate::{
    BankRatingScorer, DelayFit, MountainCarOracle, MountainCarOracleConfig, Oracle, PersonModel,
    PhraseBank, PracticeLog, ReachOracle, SimulatedTeacher, Teacher, VerbalTeacher,
};
use std::sync::Arc;
use std::time::Instant;
use tamer_env::{EnvKind, Environment, ReachArm, ReachConfig, make_env};
use tamer_learner::config::CreditWindow;
use tamer_learner::{FeedbackEvent, Learner, LearnerConfig, LearnerError};

/// Seeds of the evaluation episodes: the same starts for every run and condition, and
/// disjoint from the training episodes' seeds.
const EVAL_SEED_BASE: u64 = 1_000_000_000;

/// Distance (m) within which a reach episode counts as a success at its end.
pub const REACH_SUCCESS_RADIUS: f64 = 0.05;

/// Seconds per step at the pace a person watches `env` at: MountainCar at 10 steps/s (the
/// car's pushes last many steps), the arm at 4 (each move is its own verdict, and a
/// person needs its quarter second to see it; at 10 steps/s the simulated expert's 0.25 s
/// reaction lands two or three moves later). The shipped protocols use the same paces.
pub fn teaching_step_seconds(env: EnvKind) -> f64 {
    match env {
        EnvKind::MountainCar => 0.1,
        EnvKind::Reach => 0.25,
    }
}

/// How the teacher gives feedback.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Modality {
    /// Key presses: the person's value as it is.
    Keys,
    /// Phrases from the bank, scored; one at a time.
    Speech,
}

/// What one simulated training run does.
#[derive(Clone, Debug)]
pub struct SimulationConfig {
    pub env: EnvKind,
    pub learner: LearnerConfig,
    pub person: PersonModel,
    pub modality: Modality,
    /// Practice episodes before training, on a throw-away deep-tamer learner, from which the
    /// teacher's reaction delay is measured when the learner's credit is
    /// `fit_to_teacher` (otherwise none are run).
    pub practice_episodes: u32,
    /// Training episodes with the teacher.
    pub train_episodes: u32,
    /// Greedy evaluation episodes at the end (100: Gym's "solved" test).
    pub eval_episodes: u32,
    /// Greedy episodes after each training episode for the learning curve (0: none).
    pub curve_episodes: u32,
    /// Virtual seconds per environment step ([`teaching_step_seconds`]: a pace a person
    /// can follow).
    pub step_seconds: f64,
    /// Seconds per spoken word for the speech modality.
    pub seconds_per_word: f64,
}

/// One point of the learning curve, after a training episode.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CurvePoint {
    pub episode: u32,
    pub feedback_events: u64,
    pub train_return: f64,
    /// Mean greedy return over `curve_episodes` fixed starts (None if 0).
    pub eval_mean_return: Option<f64>,
}

/// The evaluation of a policy.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Evaluation {
    pub episodes: u32,
    pub mean_return: f64,
    pub std_return: f64,
    /// Mean return of the first 20 episodes: the paper's agent score ("20 runs").
    pub agent_score: f64,
    /// Share of episodes ending within the success radius (the arm only).
    pub success_rate: Option<f64>,
}

/// The result of one seed.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SeedResult {
    pub seed: u64,
    /// The teacher's reaction delay measured in practice (None: not fitted, or too few
    /// practice events, in which case training used the configured window).
    pub fitted_delay: Option<DelayFit>,
    /// The `time` credit window training used, `[min_delay, max_delay]` seconds (None:
    /// a `steps` window).
    pub credit_window: Option<[f64; 2]>,
    pub feedback_events: u64,
    pub training_steps: u64,
    pub eval: Evaluation,
    /// MountainCar: mean return >= -110 over the evaluation; arm: success rate >= 90%.
    pub solved: bool,
    pub wall_seconds: f64,
    pub curve: Vec<CurvePoint>,
}

/// Why a simulation could not run.
#[derive(Debug, thiserror::Error)]
pub enum SimulationError {
    #[error(transparent)]
    Learner(#[from] LearnerError),
    #[error(transparent)]
    Env(#[from] tamer_env::EnvError),
    #[error("{0}")]
    Teacher(String),
}

/// The oracle for an environment; build it once and share it across seeds (MountainCar's
/// value iteration takes a second or two).
pub fn oracle_for(env: EnvKind) -> Result<Arc<dyn Oracle>, SimulationError> {
    match env {
        EnvKind::MountainCar => Ok(Arc::new(MountainCarOracle::new(
            MountainCarOracleConfig::default(),
        ))),
        EnvKind::Reach => Ok(Arc::new(ReachOracle {
            directions: (0..7)
                .map(|a| ReachArm::action_direction(a).expect("the arm has 7 actions"))
                .collect(),
            step_size: ReachConfig::default().step_size,
        })),
    }
}

fn teacher_for(
    config: &SimulationConfig,
    oracle: Arc<dyn Oracle>,
    seed: u64,
) -> Result<Box<dyn Teacher>, SimulationError> {
    let person = SimulatedTeacher::new(oracle, config.person.clone(), seed ^ 0x5EED_7EAC)
        .map_err(SimulationError::Teacher)?;
    Ok(match config.modality {
        Modality::Keys => Box::new(person),
        Modality::Speech => {
            let bank = PhraseBank::builtin();
            let scorer = Box::new(BankRatingScorer(bank.clone()));
            Box::new(VerbalTeacher::new(
                person,
                bank,
                scorer,
                config.seconds_per_word,
            ))
        }
    })
}

/// Runs greedy episodes from the fixed evaluation starts.
pub fn evaluate(
    env: &mut dyn Environment,
    learner: &Learner,
    episodes: u32,
    kind: EnvKind,
) -> Result<Evaluation, SimulationError> {
    let mut returns = Vec::with_capacity(episodes as usize);
    let mut successes = 0u32;
    for i in 0..episodes {
        let mut obs = env.reset(EVAL_SEED_BASE + u64::from(i), None)?;
        let mut total = 0.0;
        loop {
            let step = env.step(learner.greedy_action(&obs)?)?;
            total += step.reward;
            obs = step.observation;
            if step.done() {
                break;
            }
        }
        if kind == EnvKind::Reach && gripper_distance(&obs) <= REACH_SUCCESS_RADIUS {
            successes += 1;
        }
        returns.push(total);
    }
    let n = returns.len().max(1) as f64;
    let mean = returns.iter().sum::<f64>() / n;
    let var = returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n;
    let first = &returns[..returns.len().min(20)];
    Ok(Evaluation {
        episodes,
        mean_return: mean,
        std_return: var.sqrt(),
        agent_score: first.iter().sum::<f64>() / first.len().max(1) as f64,
        success_rate: (kind == EnvKind::Reach).then(|| f64::from(successes) / n),
    })
}

/// Gripper-to-goal distance from a reach observation (gripper xyz at 0..3, goal at 6..9).
pub fn gripper_distance(obs: &[f64]) -> f64 {
    (0..3)
        .map(|i| (obs[6 + i] - obs[i]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The virtual clock and the feedback not yet due, shared by practice and training.
struct Timeline {
    clock: f64,
    pending: Vec<FeedbackEvent>,
}

/// Runs one episode from `reset_seed` with the teacher watching; returns its return.
fn run_episode(
    config: &SimulationConfig,
    env: &mut dyn Environment,
    learner: &mut Learner,
    teacher: &mut dyn Teacher,
    timeline: &mut Timeline,
    reset_seed: u64,
    mut log: Option<&mut PracticeLog>,
) -> Result<f64, SimulationError> {
    let mut obs = env.reset(reset_seed, None)?;
    let mut total = 0.0;
    loop {
        let action = learner.act(&obs)?;
        learner.record_step(&obs, action, timeline.clock)?;
        let feedback = teacher
            .watch(&obs, action, timeline.clock)
            .map_err(SimulationError::Teacher)?;
        if let Some(log) = log.as_deref_mut() {
            log.record_step(timeline.clock, &obs, action);
            if let Some(f) = &feedback {
                log.record_feedback(f.event);
            }
        }
        timeline.pending.extend(feedback.map(|f| f.event));
        let step = env.step(action)?;
        total += step.reward;
        timeline.clock += config.step_seconds;
        deliver(learner, &mut timeline.pending, timeline.clock)?;
        learner.on_env_step()?;
        obs = step.observation;
        if step.done() {
            break;
        }
    }
    timeline.clock += config.step_seconds;
    Ok(total)
}

/// Practice on a throw-away learner, then the teacher's reaction delay from it. The
/// learner is the deep-tamer preset, as in the shipped protocols' practice block (and
/// cheap: no artificial states).
fn practise(
    config: &SimulationConfig,
    env: &mut dyn Environment,
    teacher: &mut dyn Teacher,
    timeline: &mut Timeline,
    oracle: &dyn Oracle,
    seed: u64,
) -> Result<Option<DelayFit>, SimulationError> {
    let preset = LearnerConfig::deep_tamer().for_env(config.env);
    let mut learner = Learner::new(preset, env.spec(), seed ^ 0x9EAC_71CE)?;
    let mut log = PracticeLog::default();
    for episode in 0..config.practice_episodes {
        let reset_seed = seed * 100_000 + 50_000 + u64::from(episode);
        run_episode(
            config,
            env,
            &mut learner,
            teacher,
            timeline,
            reset_seed,
            Some(&mut log),
        )?;
    }
    timeline.pending.clear();
    Ok(log.fit(oracle))
}

/// Trains one learner with one teacher and evaluates it; `on_episode` is called after
/// every training episode (for a progress bar). When the learner's credit is
/// `fit_to_teacher`, practice episodes come first and fit its window to the teacher.
pub fn run_seed(
    config: &SimulationConfig,
    oracle: Arc<dyn Oracle>,
    seed: u64,
    on_episode: &mut dyn FnMut(),
) -> Result<SeedResult, SimulationError> {
    let started = Instant::now();
    let mut env = make_env(config.env);
    let mut eval_env = make_env(config.env);
    let mut teacher = teacher_for(config, oracle.clone(), seed)?;
    let mut timeline = Timeline {
        clock: 0.0,
        pending: Vec::new(),
    };
    let mut learner_config = config.learner.clone();
    let fitted_delay = if learner_config.credit.fit_to_teacher && config.practice_episodes > 0 {
        practise(
            config,
            env.as_mut(),
            teacher.as_mut(),
            &mut timeline,
            oracle.as_ref(),
            seed,
        )?
    } else {
        None
    };
    if let Some(fit) = &fitted_delay {
        learner_config.credit = learner_config.credit.fitted_to(fit.delay);
    }
    let credit = &learner_config.credit;
    let credit_window =
        (credit.window == CreditWindow::Time).then_some([credit.min_delay, credit.max_delay]);
    let mut learner = Learner::new(learner_config, env.spec(), seed)?;
    let mut curve = Vec::with_capacity(config.train_episodes as usize);
    for episode in 0..config.train_episodes {
        let train_return = run_episode(
            config,
            env.as_mut(),
            &mut learner,
            teacher.as_mut(),
            &mut timeline,
            seed * 100_000 + u64::from(episode),
            None,
        )?;
        let eval_mean_return = if config.curve_episodes > 0 {
            let e = evaluate(
                eval_env.as_mut(),
                &learner,
                config.curve_episodes,
                config.env,
            )?;
            Some(e.mean_return)
        } else {
            None
        };
        curve.push(CurvePoint {
            episode: episode + 1,
            feedback_events: learner.feedback_events(),
            train_return,
            eval_mean_return,
        });
        on_episode();
    }
    deliver(&mut learner, &mut timeline.pending, f64::INFINITY)?;
    let eval = evaluate(
        eval_env.as_mut(),
        &learner,
        config.eval_episodes,
        config.env,
    )?;
    let solved = match config.env {
        EnvKind::Reach => eval.success_rate.unwrap_or(0.0) >= 0.9,
        _ => env
            .spec()
            .solved_mean_return
            .is_some_and(|line| eval.mean_return >= line),
    };
    Ok(SeedResult {
        seed,
        fitted_delay,
        credit_window,
        feedback_events: learner.feedback_events(),
        training_steps: learner.training_steps(),
        eval,
        solved,
        wall_seconds: started.elapsed().as_secs_f64(),
        curve,
    })
}

/// Gives the learner every pending event whose time has come, in time order.
fn deliver(
    learner: &mut Learner,
    pending: &mut Vec<FeedbackEvent>,
    now: f64,
) -> Result<(), LearnerError> {
    pending.sort_by(|a, b| a.time.total_cmp(&b.time));
    let due = pending.partition_point(|e| e.time <= now);
    for event in pending.drain(..due) {
        learner.give_feedback(event)?;
    }
    Ok(())
}
