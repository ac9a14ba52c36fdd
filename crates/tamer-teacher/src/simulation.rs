//! Training a learner with a simulated teacher on a virtual clock, then evaluating it.
//!
//! Each step: the learner picks an action, the step is recorded and shown to the teacher
//! at the clock's time, the environment steps, the clock advances by `step_seconds`, the
//! feedback whose (delayed) time has come is delivered, and the learner counts the step
//! for its replay schedule. Nothing waits on the wall clock, so it runs at full speed.
//!
//! In the pause conditions the agent halts as the study engine halts it: from a key press
//! for `key_pause_seconds`, and from a speech onset until the utterance ends. A halt
//! starts when its feedback is delivered, at the first step boundary after the key press
//! or onset (the steps already taken stand, as in the study), and no steps, feedback on
//! new steps or replay happen inside it.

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
    /// The pause conditions' halts in training (None: the agent never waits for the
    /// teacher). Practice never halts, as the shipped protocols' practice block does not.
    pub pauses: Option<Pauses>,
}

/// How the agent waits for its teacher in the pause conditions (the study protocol's
/// `pauses` section).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pauses {
    /// Seconds the agent halts after a key press (the shipped protocols: 2). After a
    /// spoken phrase it halts until the phrase ends.
    pub key_pause_seconds: f64,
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
    /// Seconds the training episodes took on the virtual clock, halts included: how long
    /// the condition would keep a participant at the simulated pace.
    pub training_seconds: f64,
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
    pending: Vec<PendingFeedback>,
    /// Halts for feedback (training in a pause condition).
    pauses: Option<Pauses>,
}

/// Feedback on its way to the learner, with the end of the halt it causes.
struct PendingFeedback {
    event: FeedbackEvent,
    halt_until: Option<f64>,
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
        timeline.pending.extend(feedback.map(|f| PendingFeedback {
            halt_until: timeline.pauses.map(|p| match &f.utterance {
                Some(u) => u.end,
                None => f.event.time + p.key_pause_seconds,
            }),
            event: f.event,
        }));
        let step = env.step(action)?;
        total += step.reward;
        timeline.clock += config.step_seconds;
        let mut halt_until = deliver(learner, &mut timeline.pending, timeline.clock)?;
        learner.on_env_step()?;
        // Feedback on earlier steps may land inside a halt and lengthen it.
        while halt_until > timeline.clock {
            timeline.clock = halt_until;
            halt_until = deliver(learner, &mut timeline.pending, timeline.clock)?;
        }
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
        pauses: None,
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
    timeline.pauses = config.pauses;
    let training_started = timeline.clock;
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
    let training_seconds = timeline.clock - training_started;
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
        training_seconds,
        eval,
        solved,
        wall_seconds: started.elapsed().as_secs_f64(),
        curve,
    })
}

/// Gives the learner every pending event whose time has come, in time order; returns the
/// latest end of the halts they cause (-inf: none).
fn deliver(
    learner: &mut Learner,
    pending: &mut Vec<PendingFeedback>,
    now: f64,
) -> Result<f64, LearnerError> {
    pending.sort_by(|a, b| a.event.time.total_cmp(&b.event.time));
    let due = pending.partition_point(|p| p.event.time <= now);
    let mut halt_until = f64::NEG_INFINITY;
    for p in pending.drain(..due) {
        learner.give_feedback(p.event)?;
        halt_until = halt_until.max(p.halt_until.unwrap_or(f64::NEG_INFINITY));
    }
    Ok(halt_until)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{TeacherFeedback, Utterance};

    /// Reacts to every tenth step it is shown, 0.05 s after it, with a key press or a
    /// 0.7 s phrase; remembers when it was shown each step.
    struct EveryTenthStep {
        spoken: bool,
        shown_at: Vec<f64>,
    }

    impl Teacher for EveryTenthStep {
        fn watch(
            &mut self,
            _observation: &[f64],
            _action: usize,
            time: f64,
        ) -> Result<Option<TeacherFeedback>, String> {
            self.shown_at.push(time);
            if !(self.shown_at.len() - 1).is_multiple_of(10) {
                return Ok(None);
            }
            let onset = time + 0.05;
            Ok(Some(TeacherFeedback {
                event: FeedbackEvent {
                    value: 1.0,
                    time: onset,
                },
                oracle_value: 1.0,
                utterance: self.spoken.then(|| Utterance {
                    text: "good job".into(),
                    onset,
                    end: onset + 0.7,
                }),
            }))
        }
    }

    /// One MountainCar episode at 10 steps/s; the times the teacher saw the steps at.
    fn episode_times(pauses: Option<Pauses>, spoken: bool) -> Vec<f64> {
        let config = SimulationConfig {
            env: EnvKind::MountainCar,
            learner: LearnerConfig::deep_tamer(),
            person: PersonModel::expert(),
            modality: Modality::Keys,
            practice_episodes: 0,
            train_episodes: 1,
            eval_episodes: 1,
            curve_episodes: 0,
            step_seconds: 0.1,
            seconds_per_word: 0.35,
            pauses,
        };
        let mut env = make_env(EnvKind::MountainCar);
        let mut learner = Learner::new(config.learner.clone(), env.spec(), 7).unwrap();
        let mut teacher = EveryTenthStep {
            spoken,
            shown_at: Vec::new(),
        };
        let mut timeline = Timeline {
            clock: 0.0,
            pending: Vec::new(),
            pauses,
        };
        run_episode(
            &config,
            env.as_mut(),
            &mut learner,
            &mut teacher,
            &mut timeline,
            3,
            None,
        )
        .unwrap();
        assert_eq!(
            learner.feedback_events(),
            teacher.shown_at.len().div_ceil(10) as u64
        );
        teacher.shown_at
    }

    /// The gaps between consecutive steps shown, rounded to milliseconds.
    fn gaps_ms(times: &[f64]) -> Vec<i64> {
        times
            .windows(2)
            .map(|w| ((w[1] - w[0]) * 1000.0).round() as i64)
            .collect()
    }

    #[test]
    fn the_agent_halts_for_feedback_only_in_the_pause_conditions() {
        let pauses = Some(Pauses {
            key_pause_seconds: 2.0,
        });
        // No pauses: a step every 0.1 s. The untrained car never reaches the flag, so
        // the episode is MountainCar's 200 steps.
        let plain = gaps_ms(&episode_times(None, false));
        assert_eq!(plain.len(), 199);
        assert!(plain.iter().all(|&g| g == 100), "{plain:?}");
        // Key pauses: the press 0.05 s after every tenth step halts the agent until 2 s
        // after it, so the next step comes 2.05 s after the judged one.
        let keys = gaps_ms(&episode_times(pauses, false));
        let spoken = gaps_ms(&episode_times(pauses, true));
        for (gaps, halted_gap) in [(keys, 2050), (spoken, 750)] {
            assert_eq!(gaps.len(), 199);
            for (i, g) in gaps.iter().enumerate() {
                let expected = if i.is_multiple_of(10) {
                    halted_gap
                } else {
                    100
                };
                assert_eq!(*g, expected, "gap after step {i}");
            }
        }
    }
}
