//! The learner the study engine drives step by step.
//!
//! ```text
//! start_episode()               a new episode: no credit window spans its start
//! record_step(obs, action, t)   the agent took `action` in `obs`, shown at time t
//! give_feedback(event)          credit the recent pairs, store the window, update once
//! on_env_step()                 every N environment steps, a minibatch from the buffer
//! act(obs)                      the training move: argmax_a H(obs, a), or a random one
//! greedy_action(obs)            the evaluated policy: argmax of H, or of its weight average
//! ```
//! Times are seconds on the caller's clock, so a virtual clock drives it in tests and
//! simulations and the wall clock drives it in a study.

use crate::LearnerError;
use crate::config::{
    CreditWindow, DecayCounts, LearnerConfig, MAX_FOURIER_FEATURES, TargetLabelAt, TargetUpdate,
};
use crate::equations::{
    artificial_label, epsilon, sample_artificial_state, step_credit, time_credit,
};
use crate::network::{FrozenNetwork, HNetwork, Normaliser, fourier_feature_count};
use candle_core::Tensor;
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use tamer_env::{EnvSpec, Observation};

/// Pairs kept for crediting; far more than any window needs (4 s at 100 steps/s).
const HISTORY_CAPACITY: usize = 1024;

/// One piece of feedback from the teacher.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FeedbackEvent {
    /// h, on the paper's scale [-2, 2] (very negative .. very positive).
    pub value: f64,
    /// When the teacher gave it (for speech, the utterance's onset), in seconds on the
    /// same clock as the recorded steps.
    pub time: f64,
}

/// Spoken advice: the teacher said which action to take.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdviceEvent {
    /// The advised action.
    pub action: usize,
    /// When the teacher gave it (the utterance's onset), on the steps' clock.
    pub time: f64,
}

/// Advice being followed by [`Learner::act`].
#[derive(Clone, Debug)]
struct Following {
    action: usize,
    moves_left: u32,
    /// The state on screen when the advice came.
    from: Option<Observation>,
    /// The states the advised action was taken in ([`crate::AdviceConfig::train_followed`]).
    visited: Vec<Observation>,
}

/// What a call that may train reports.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct UpdateReport {
    /// State-action pairs the feedback was credited to (0: nothing recorded before it).
    pub credited_pairs: usize,
    /// The loss of the update (mean per feedback window), if one ran.
    pub loss: Option<f64>,
    /// Eq. 2's epsilon used in the update.
    pub epsilon: f64,
    /// Training steps (gradient updates) so far, N in Eq. 2.
    pub training_steps: u64,
}

/// A recorded state-action pair.
#[derive(Clone, Copy, Debug)]
struct Experience {
    obs: Observation,
    action: usize,
    time: f64,
    /// Which episode it belongs to ([`Learner::start_episode`] counts them).
    episode: u64,
}

/// A credited pair with its label: (s_t, a_t, c_t) and the h it is trained towards.
#[derive(Clone, Copy, Debug)]
struct CreditedPair {
    obs: Observation,
    action: usize,
    weight: f64,
    /// The feedback value, or for advice the advised or other-action label.
    h: f64,
}

/// One feedback event (or piece of advice) with the pairs it was credited to: what the
/// buffer replays.
#[derive(Clone, Debug)]
struct FeedbackWindow {
    pairs: Vec<CreditedPair>,
}

/// Deep TAMER with the paper's hypersphere noise injection and target network.
pub struct Learner {
    config: LearnerConfig,
    low: Vec<f64>,
    high: Vec<f64>,
    std_floors: Vec<f64>,
    normaliser: Normaliser,
    network: HNetwork,
    target: Option<FrozenNetwork>,
    /// The running average of H's weights that evaluation acts on (`evaluation_average_tau`).
    average: Option<FrozenNetwork>,
    optimizer: AdamW,
    history: VecDeque<Experience>,
    /// Episodes started so far: the episode of the next recorded pair.
    episode: u64,
    buffer: VecDeque<FeedbackWindow>,
    following: Option<Following>,
    rng: ChaCha8Rng,
    env_steps: u64,
    training_steps: u64,
    feedback_events: u64,
    /// Running average of the verdicts' agreement with H (`noise.trust_verdicts`).
    agreement: f64,
}

impl Learner {
    /// A fresh learner for an environment; `seed` fixes the initial weights, the
    /// artificial states, replay sampling and exploration.
    pub fn new(config: LearnerConfig, spec: &EnvSpec, seed: u64) -> Result<Self, LearnerError> {
        config.validate()?;
        let (low, high) = (spec.observation_low(), spec.observation_high());
        let inputs = network_inputs(&config.network.inputs, spec)?;
        let order = config.network.fourier_order;
        let features = fourier_feature_count(inputs.len(), order);
        if features > MAX_FOURIER_FEATURES {
            return Err(LearnerError::invalid(
                "network.fourier_order",
                format!(
                    "is {order}, which over {} inputs gives {features} features; at most \
                     {MAX_FOURIER_FEATURES}: lower the order or name fewer network.inputs",
                    inputs.len()
                ),
            ));
        }
        let normaliser = Normaliser::new(&low, &high, inputs, order);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let network = HNetwork::new(
            normaliser.width(),
            &config.network.hidden_layers,
            spec.num_actions(),
            &mut rng,
        )?;
        Self::with_network(config, low, high, normaliser, network, rng)
    }

    /// A learner around a given network (tests with hand-set weights).
    fn with_network(
        config: LearnerConfig,
        low: Vec<f64>,
        high: Vec<f64>,
        normaliser: Normaliser,
        network: HNetwork,
        rng: ChaCha8Rng,
    ) -> Result<Self, LearnerError> {
        let target = if config.target.enabled {
            Some(network.freeze()?)
        } else {
            None
        };
        let average = if config.evaluation_average_tau > 0.0 {
            Some(network.freeze()?)
        } else {
            None
        };
        let optimizer = AdamW::new(
            network.vars(),
            ParamsAdamW {
                lr: config.network.learning_rate,
                weight_decay: 0.0,
                ..ParamsAdamW::default()
            },
        )?;
        let std_floors = low
            .iter()
            .zip(&high)
            .map(|(l, h)| config.noise.min_std_fraction * (h - l))
            .collect();
        Ok(Self {
            normaliser,
            low,
            high,
            std_floors,
            network,
            target,
            average,
            optimizer,
            history: VecDeque::with_capacity(HISTORY_CAPACITY),
            episode: 0,
            buffer: VecDeque::new(),
            following: None,
            rng,
            env_steps: 0,
            training_steps: 0,
            feedback_events: 0,
            agreement: 1.0,
            config,
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &LearnerConfig {
        &self.config
    }

    /// Adam's step size now: `network.learning_rate`, decayed by the feedback events so
    /// far when `network.learning_rate_decay_events` is set.
    pub fn learning_rate(&self) -> f64 {
        let n = &self.config.network;
        if n.learning_rate_decay_events > 0.0 {
            n.learning_rate / (1.0 + self.feedback_events as f64 / n.learning_rate_decay_events)
        } else {
            n.learning_rate
        }
    }

    /// Feedback events and pieces of advice received (and credited to at least one pair).
    pub fn feedback_events(&self) -> u64 {
        self.feedback_events
    }

    /// Training steps so far (N in Eq. 2).
    pub fn training_steps(&self) -> u64 {
        self.training_steps
    }

    /// Feedback windows in the buffer.
    pub fn buffered_windows(&self) -> usize {
        self.buffer.len()
    }

    /// Eq. 2's epsilon now.
    pub fn epsilon(&self) -> f64 {
        let t = &self.config.target;
        let n = match t.decay_counts {
            DecayCounts::TrainingSteps => self.training_steps,
            DecayCounts::FeedbackEvents => self.feedback_events,
        };
        epsilon(n, t.eps_start, t.eps_end, t.eps_decay)
    }

    fn check_observation(&self, obs: &[f64]) -> Result<(), LearnerError> {
        if obs.len() != self.low.len() {
            return Err(LearnerError::ObservationDim {
                expected: self.low.len(),
                got: obs.len(),
            });
        }
        match obs.iter().position(|x| !x.is_finite()) {
            Some(i) => Err(LearnerError::NonFinite {
                what: format!("observation[{i}]"),
                value: obs[i],
            }),
            None => Ok(()),
        }
    }

    /// Records that the agent took `action` in `obs`, shown to the teacher at `time`.
    pub fn record_step(
        &mut self,
        obs: &[f64],
        action: usize,
        time: f64,
    ) -> Result<(), LearnerError> {
        self.check_observation(obs)?;
        if action >= self.network.num_actions() {
            return Err(LearnerError::ActionOutOfRange {
                action,
                num_actions: self.network.num_actions(),
            });
        }
        if !time.is_finite() {
            return Err(LearnerError::NonFinite {
                what: "step time".into(),
                value: time,
            });
        }
        if let Some(last) = self.history.back()
            && time < last.time
        {
            return Err(LearnerError::ClockWentBackwards {
                time,
                previous: last.time,
            });
        }
        if self.history.len() == HISTORY_CAPACITY {
            self.history.pop_front();
        }
        self.history.push_back(Experience {
            obs: Observation::from_slice(obs),
            action,
            time,
            episode: self.episode,
        });
        Ok(())
    }

    /// Marks the start of a new episode: the pairs recorded from now on belong to it. A
    /// feedback event is credited only to pairs of the episode on screen at its time (the
    /// last pair shown at or before it), so no window spans an episode boundary: a verdict
    /// on a fresh start is not about how the last episode ended, and a verdict on the end
    /// that is scored after the next episode began (speech) still credits the ended one.
    pub fn start_episode(&mut self) -> Result<(), LearnerError> {
        self.stop_following()?;
        self.episode += 1;
        Ok(())
    }

    /// Credits a feedback event to the recent pairs (the configured window), stores the
    /// window in the feedback buffer and, if configured, trains on it at once.
    pub fn give_feedback(&mut self, event: FeedbackEvent) -> Result<UpdateReport, LearnerError> {
        for (what, value) in [
            ("feedback value", event.value),
            ("feedback time", event.time),
        ] {
            if !value.is_finite() {
                return Err(LearnerError::NonFinite {
                    what: what.into(),
                    value,
                });
            }
        }
        if !(-2.0..=2.0).contains(&event.value) {
            return Err(LearnerError::FeedbackOutOfRange { value: event.value });
        }
        let credited = self.credited(event.time);
        let report = self.report(credited.len(), None);
        if credited.is_empty() {
            return Ok(report);
        }
        self.feedback_events += 1;
        self.measure_agreement(event.value, &credited)?;
        let window = self.feedback_window(event.value, credited);
        self.learn_from(window, report)
    }

    /// How far the teacher is trusted, in [0, 1]: `2 * agreement - 1` with
    /// `noise.trust_verdicts` set, else 1. It scales the artificial states' spread and weight.
    pub fn trust(&self) -> f64 {
        if self.config.noise.trust_verdicts > 0.0 {
            (2.0 * self.agreement - 1.0).max(0.0)
        } else {
            1.0
        }
    }

    /// Folds into the running agreement whether verdict `h` has the sign of H's prediction
    /// for the credited moves (their weighted mean), before H learns from it.
    fn measure_agreement(
        &mut self,
        h: f64,
        credited: &[(Experience, f64)],
    ) -> Result<(), LearnerError> {
        let verdicts = self.config.noise.trust_verdicts;
        if verdicts <= 0.0 {
            return Ok(());
        }
        let mut predicted = 0.0;
        for (e, weight) in credited {
            predicted += weight * self.predict(&e.obs)?[e.action];
        }
        let agrees = if predicted * h > 0.0 { 1.0 } else { 0.0 };
        let rate = 1.0 / verdicts.max(1.0);
        self.agreement += rate * (agrees - self.agreement);
        Ok(())
    }

    /// The window that trains the judged moves towards `h` and, with `credit.contrast`,
    /// the moves not taken at the same states the other way.
    fn feedback_window(&self, h: f64, states: Vec<(Experience, f64)>) -> FeedbackWindow {
        let contrast = self.config.credit.contrast;
        let actions = self.network.num_actions();
        // With one action the filter below leaves no other, so the label's divisor is only
        // kept from 0.
        let others = if contrast > 0.0 { actions } else { 0 };
        let other_label = -h / (actions.max(2) - 1) as f64;
        FeedbackWindow {
            pairs: states
                .into_iter()
                .flat_map(|(e, weight)| {
                    let taken = CreditedPair {
                        obs: e.obs,
                        action: e.action,
                        weight,
                        h,
                    };
                    let not_taken =
                        (0..others)
                            .filter(move |&a| a != e.action)
                            .map(move |action| CreditedPair {
                                obs: e.obs,
                                action,
                                weight: weight * contrast,
                                h: other_label,
                            });
                    std::iter::once(taken).chain(not_taken)
                })
                .collect(),
        }
    }

    /// Stores a new window in the buffer and, if configured, trains on it at once.
    fn learn_from(
        &mut self,
        window: FeedbackWindow,
        mut report: UpdateReport,
    ) -> Result<UpdateReport, LearnerError> {
        if self.config.replay.update_on_feedback {
            report.epsilon = self.epsilon();
            let replayed = self.sample_buffer(self.config.replay.replayed_with_feedback);
            let mut batch: Vec<&FeedbackWindow> = replayed.iter().collect();
            batch.push(&window);
            let loss = self.train(&batch)?;
            report.loss = Some(loss);
            report.training_steps = self.training_steps;
        }
        if self.buffer.len() == self.config.replay.capacity {
            self.buffer.pop_front();
        }
        self.buffer.push_back(window);
        Ok(report)
    }

    /// The recorded pairs a verdict given at `time` is credited to, with their weights c_t:
    /// the configured window over the pairs of the episode on screen at `time`.
    fn credited(&self, time: f64) -> Vec<(Experience, f64)> {
        self.credited_in(time, None)
    }

    /// [`Learner::credited`], or with `span` `(min_delay, max_delay)`: uniform over the
    /// states shown in `[time - max_delay, time - min_delay]`.
    fn credited_in(&self, time: f64, span: Option<(f64, f64)>) -> Vec<(Experience, f64)> {
        let on_screen = self
            .history
            .iter()
            .rev()
            .find(|e| e.time <= time)
            .map(|e| e.episode);
        let (first, times): (usize, Vec<f64>) = match on_screen {
            Some(episode) => {
                let first = self
                    .history
                    .iter()
                    .position(|e| e.episode == episode)
                    .unwrap_or(0);
                let times = (self.history.iter().skip(first))
                    .take_while(|e| e.episode == episode)
                    .map(|e| e.time)
                    .collect();
                (first, times)
            }
            None => (0, Vec::new()),
        };
        let c = &self.config.credit;
        let credited = match (span, c.window) {
            (Some((min_delay, max_delay)), _) => time_credit(&times, time, min_delay, max_delay),
            (None, CreditWindow::Steps) => step_credit(
                &times,
                time,
                c.steps,
                c.step_weight.unwrap_or(1.0 / c.steps as f64),
            ),
            (None, CreditWindow::Time) => time_credit(&times, time, c.min_delay, c.max_delay),
        };
        credited
            .into_iter()
            .map(|(i, weight)| (self.history[first + i], weight))
            .collect()
    }

    /// Policy shaping from spoken advice ("go left"): trains H towards
    /// `advice.advised_label` for the advised action and `advice.other_label` for every
    /// other action, at the states the advice is credited to (the same window as feedback,
    /// from its onset; artificial states around them where the condition uses them), and
    /// makes [`Learner::act`] take the advised action for the next `advice.follow_steps`
    /// moves, or until the state has moved `advice.follow_radius` away from where it was
    /// given. Refused unless `advice.enabled`.
    pub fn give_advice(&mut self, advice: AdviceEvent) -> Result<UpdateReport, LearnerError> {
        let config = self.config.advice.clone();
        if !config.enabled {
            return Err(LearnerError::invalid(
                "advice.enabled",
                "is false, so this learner takes no advice",
            ));
        }
        let actions = self.network.num_actions();
        if advice.action >= actions {
            return Err(LearnerError::ActionOutOfRange {
                action: advice.action,
                num_actions: actions,
            });
        }
        if !advice.time.is_finite() {
            return Err(LearnerError::NonFinite {
                what: "advice time".into(),
                value: advice.time,
            });
        }
        self.stop_following()?;
        self.following = Some(Following {
            action: advice.action,
            moves_left: config.follow_steps,
            from: self.history.back().map(|e| e.obs),
            visited: Vec::new(),
        });
        let credited = if config.credit_seconds > 0.0 {
            self.credited_in(advice.time, Some((0.0, config.credit_seconds)))
        } else {
            self.credited(advice.time)
        };
        let report = self.report(credited.len(), None);
        if credited.is_empty() {
            return Ok(report);
        }
        self.feedback_events += 1;
        let window = self.advice_window(advice.action, credited);
        self.learn_from(window, report)
    }

    /// The window that trains `advised` above the other actions at `states`.
    fn advice_window(&self, advised: usize, states: Vec<(Experience, f64)>) -> FeedbackWindow {
        let a = &self.config.advice;
        let actions = self.network.num_actions();
        FeedbackWindow {
            pairs: states
                .into_iter()
                .flat_map(|(e, weight)| {
                    (0..actions).map(move |action| CreditedPair {
                        obs: e.obs,
                        action,
                        weight,
                        h: if action == advised {
                            a.advised_label
                        } else {
                            a.other_label
                        },
                    })
                })
                .collect(),
        }
    }

    /// Ends the advice being followed; with [`crate::AdviceConfig::train_followed`], H learns
    /// the advised action at the states it was taken in, each weighing 1 / their number.
    fn stop_following(&mut self) -> Result<(), LearnerError> {
        let Some(following) = self.following.take() else {
            return Ok(());
        };
        let n = following.visited.len();
        if !self.config.advice.train_followed || n == 0 {
            return Ok(());
        }
        let states = (following.visited.into_iter())
            .map(|obs| {
                let e = Experience {
                    obs,
                    action: following.action,
                    time: 0.0,
                    episode: self.episode,
                };
                (e, 1.0 / n as f64)
            })
            .collect();
        let window = self.advice_window(following.action, states);
        let report = self.report(n, None);
        self.learn_from(window, report).map(|_| ())
    }

    /// The advised action, while advice given earlier still holds in `obs`.
    fn advised_move(&mut self, obs: &[f64]) -> Result<Option<usize>, LearnerError> {
        let radius = self.config.advice.follow_radius;
        let Some(following) = self.following.as_mut() else {
            return Ok(None);
        };
        let moved_on = radius > 0.0
            && following.from.is_some_and(|from| {
                let d2: f64 = (from.as_slice().iter().zip(obs))
                    .zip(self.low.iter().zip(&self.high))
                    .map(|((a, b), (l, h))| ((a - b) / (h - l)).powi(2))
                    .sum();
                d2.sqrt() > radius
            });
        if following.moves_left == 0 || moved_on {
            self.stop_following()?;
            return Ok(None);
        }
        following.moves_left -= 1;
        following.visited.push(Observation::from_slice(obs));
        Ok(Some(following.action))
    }

    /// Counts an environment step; every `replay_every` steps runs [`Learner::replay`]
    /// `updates_per_replay` times. Returns the last update's report when one ran.
    pub fn on_env_step(&mut self) -> Result<Option<UpdateReport>, LearnerError> {
        self.env_steps += 1;
        if !self
            .env_steps
            .is_multiple_of(u64::from(self.config.replay.replay_every))
        {
            return Ok(None);
        }
        let mut last = None;
        for _ in 0..self.config.replay.updates_per_replay {
            last = self.replay()?;
        }
        Ok(last)
    }

    /// One update on a minibatch of `batch_size` windows drawn uniformly without
    /// replacement from the buffer (all of them while it holds fewer); `None` when the
    /// buffer is empty.
    pub fn replay(&mut self) -> Result<Option<UpdateReport>, LearnerError> {
        if self.buffer.is_empty() {
            return Ok(None);
        }
        let windows = self.sample_buffer(self.config.replay.batch_size);
        let eps = self.epsilon();
        let loss = self.train(&windows.iter().collect::<Vec<_>>())?;
        let mut report = self.report(0, Some(loss));
        report.epsilon = eps;
        Ok(Some(report))
    }

    /// `count` windows drawn uniformly without replacement from the buffer (all of them
    /// while it holds fewer). Draws no random number when `count` is 0.
    fn sample_buffer(&mut self, count: usize) -> Vec<FeedbackWindow> {
        let n = self.buffer.len();
        if count == 0 || n == 0 {
            return Vec::new();
        }
        rand::seq::index::sample(&mut self.rng, n, count.min(n))
            .iter()
            .map(|i| self.buffer[i].clone())
            .collect()
    }

    fn report(&self, credited_pairs: usize, loss: Option<f64>) -> UpdateReport {
        UpdateReport {
            credited_pairs,
            loss,
            epsilon: self.epsilon(),
            training_steps: self.training_steps,
        }
    }

    /// Predicted feedback H(obs, a) for every action, from the network being trained.
    pub fn predict(&self, obs: &[f64]) -> Result<Vec<f64>, LearnerError> {
        let x = self.normalised(obs)?;
        let h = self.network.predict_one(&x)?;
        Ok(h.into_iter().map(f64::from).collect())
    }

    /// The trained policy's action, for evaluation runs: argmax over the predicted
    /// feedback of the weight average when `evaluation_average_tau` is set, else of H
    /// itself. Ties go to the lowest action index.
    pub fn greedy_action(&self, obs: &[f64]) -> Result<usize, LearnerError> {
        let x = self.normalised(obs)?;
        let h = match &self.average {
            Some(average) => average
                .forward(&self.network.batch(&x)?)?
                .squeeze(0)?
                .to_vec1()?,
            None => self.network.predict_one(&x)?,
        };
        Ok(argmax(&h))
    }

    /// The training move: argmax_a H(obs, a) of the network being trained, so the teacher
    /// always judges the network their feedback shapes; with probability
    /// `exploration_epsilon` a uniformly random action instead; while advice holds (see
    /// [`Learner::give_advice`]), the advised action.
    pub fn act(&mut self, obs: &[f64]) -> Result<usize, LearnerError> {
        let x = self.normalised(obs)?;
        if let Some(action) = self.advised_move(obs)? {
            return Ok(action);
        }
        let eps = self.config.exploration_epsilon;
        if eps > 0.0 && self.rng.random::<f64>() < eps {
            return Ok(self.rng.random_range(0..self.network.num_actions()));
        }
        Ok(argmax(&self.network.predict_one(&x)?))
    }

    /// A checked observation, normalised as the network's input.
    fn normalised(&self, obs: &[f64]) -> Result<Vec<f32>, LearnerError> {
        self.check_observation(obs)?;
        let mut x = Vec::with_capacity(obs.len());
        self.normaliser.push(obs, &mut x);
        Ok(x)
    }

    /// One Adam step on Eq. 3 + 4 summed over the windows' credited pairs, divided by the
    /// number of windows. Artificial states are drawn afresh on every update.
    fn train(&mut self, windows: &[&FeedbackWindow]) -> Result<f64, LearnerError> {
        let rows = self.rows(windows)?;
        let inputs = self.network.batch(&rows.inputs)?;
        let actions = self.network.num_actions();
        let (value, grads) = self
            .network
            .forward_backward(&inputs, |outputs| rows.loss_and_gradient(outputs, actions))?;
        self.optimizer.set_learning_rate(self.learning_rate());
        self.optimizer.step(&grads)?;
        self.training_steps += 1;
        if let Some(average) = self.average.as_mut() {
            average.follow(&self.network, self.config.evaluation_average_tau)?;
        }
        let t = &self.config.target;
        if let Some(target) = self.target.as_mut() {
            match t.update {
                TargetUpdate::Soft => target.follow(&self.network, t.tau)?,
                TargetUpdate::Copy if self.training_steps.is_multiple_of(t.copy_every) => {
                    target.follow(&self.network, 1.0)?
                }
                TargetUpdate::Copy => {}
            }
        }
        Ok(value)
    }

    /// The rows of one update: every credited pair and its artificial states (drawn afresh),
    /// each with its action, label (h, or Eq. 4's mix for an artificial state) and c_t.
    fn rows(&mut self, windows: &[&FeedbackWindow]) -> Result<TrainingRows, LearnerError> {
        let dim = self.low.len();
        let width = self.normaliser.width();
        let k = self.config.noise.artificial_states;
        let pairs: Vec<(&CreditedPair, f64)> = windows
            .iter()
            .flat_map(|w| w.pairs.iter().map(|p| (p, p.h)))
            .collect();
        let rows = pairs.len() * (1 + k);
        let mut x = Vec::with_capacity(rows * width);
        let mut actions = Vec::with_capacity(rows);
        let mut labels = Vec::with_capacity(rows);
        let mut weights = Vec::with_capacity(rows);
        for (p, h) in &pairs {
            self.normaliser.push(&p.obs, &mut x);
            actions.push(p.action as u32);
            labels.push(*h as f32);
            weights.push(p.weight as f32);
        }
        if k > 0 {
            let noise = &self.config.noise;
            let trust = self.trust();
            // On the stack: rows are built for every replay update, once an environment step.
            let mut floors = [0.0; tamer_env::MAX_OBSERVATION_DIM];
            for (scaled, floor) in floors.iter_mut().zip(&self.std_floors) {
                *scaled = floor * trust;
            }
            let floors = &floors[..self.std_floors.len()];
            let mut artificial = [0.0; tamer_env::MAX_OBSERVATION_DIM];
            for (p, _) in &pairs {
                for _ in 0..k {
                    sample_artificial_state(
                        &p.obs,
                        &self.low,
                        &self.high,
                        noise.c * trust,
                        noise.reading,
                        floors,
                        &mut self.rng,
                        &mut artificial[..dim],
                    );
                    self.normaliser.push(&artificial[..dim], &mut x);
                    actions.push(p.action as u32);
                    weights.push((p.weight * trust) as f32);
                }
            }
            let real = pairs.len();
            match &self.target {
                None => {
                    for (_, h) in &pairs {
                        labels.extend(std::iter::repeat_n(*h as f32, k));
                    }
                }
                Some(target) => {
                    let eps = self.epsilon();
                    let (from, count) = match self.config.target.label_at {
                        TargetLabelAt::RealState => (0, real),
                        TargetLabelAt::ArtificialState => (real, real * k),
                    };
                    let inputs = self
                        .network
                        .batch(&x[from * width..(from + count) * width])?;
                    let idx = Tensor::from_slice(
                        &actions[from..from + count],
                        (count, 1),
                        inputs.device(),
                    )?;
                    let phi: Vec<f32> = target
                        .forward(&inputs)?
                        .gather(&idx, 1)?
                        .squeeze(1)?
                        .to_vec1()?;
                    for (j, (_, h)) in pairs.iter().enumerate() {
                        for i in 0..k {
                            let at = match self.config.target.label_at {
                                TargetLabelAt::RealState => j,
                                TargetLabelAt::ArtificialState => j * k + i,
                            };
                            labels.push(artificial_label(f64::from(phi[at]), *h, eps) as f32);
                        }
                    }
                }
            }
        }
        Ok(TrainingRows {
            inputs: x,
            actions,
            labels,
            weights,
            windows: windows.len(),
        })
    }
}

/// The index of the largest value; ties go to the lowest index.
fn argmax(values: &[f32]) -> usize {
    values
        .iter()
        .enumerate()
        .fold(0, |best, (i, &v)| if v > values[best] { i } else { best })
}

/// The indices of the observation dimensions named in `network.inputs` (all of them when
/// it is empty); an unknown or repeated name is an error that lists the valid ones.
fn network_inputs(names: &[String], spec: &EnvSpec) -> Result<Vec<usize>, LearnerError> {
    if names.is_empty() {
        return Ok((0..spec.observation_dim()).collect());
    }
    let mut inputs = Vec::with_capacity(names.len());
    for (k, name) in names.iter().enumerate() {
        let field = format!("network.inputs[{k}]");
        let Some(i) = spec.observation.iter().position(|d| d.name == name) else {
            let known: Vec<&str> = spec.observation.iter().map(|d| d.name).collect();
            return Err(LearnerError::invalid(
                &field,
                format!(
                    "is '{name}', which {} does not observe; choose from {}",
                    spec.id,
                    known.join(", ")
                ),
            ));
        };
        if inputs.contains(&i) {
            return Err(LearnerError::invalid(&field, format!("repeats '{name}'")));
        }
        inputs.push(i);
    }
    Ok(inputs)
}

/// One update's rows, normalised: what Eq. 3 + 4 sums over.
struct TrainingRows {
    /// `[rows, observation dim]`, row-major.
    inputs: Vec<f32>,
    actions: Vec<u32>,
    labels: Vec<f32>,
    /// c_t of the pair each row belongs to.
    weights: Vec<f32>,
    /// Feedback windows the rows came from (the loss is the mean per window).
    windows: usize,
}

impl TrainingRows {
    /// Eq. 3 + 4 over the rows, sum of c_t (H(s, a) - label)^2 divided by the windows,
    /// from the network's outputs `[rows, num_actions]`, and its gradient with respect to
    /// those outputs (non-zero only at each row's action).
    fn loss_and_gradient(&self, outputs: &[f32], num_actions: usize) -> (f64, Vec<f32>) {
        let scale = 1.0 / self.windows as f64;
        let mut loss = 0.0;
        let mut gradient = vec![0.0f32; outputs.len()];
        for (r, ((&a, &label), &weight)) in self
            .actions
            .iter()
            .zip(&self.labels)
            .zip(&self.weights)
            .enumerate()
        {
            let at = r * num_actions + a as usize;
            let error = f64::from(outputs[at]) - f64::from(label);
            loss += f64::from(weight) * error * error;
            gradient[at] = (2.0 * f64::from(weight) * error * scale) as f32;
        }
        (loss * scale, gradient)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::equations::tuple_loss;

    impl Learner {
        /// Eq. 3 + 4's loss over the windows for the current network (artificial states
        /// drawn as an update would).
        fn loss(&mut self, windows: &[&FeedbackWindow]) -> Result<f32, LearnerError> {
            let rows = self.rows(windows)?;
            let outputs = self.network.forward(&self.network.batch(&rows.inputs)?)?;
            let outputs: Vec<f32> = outputs.flatten_all()?.to_vec1()?;
            Ok(rows
                .loss_and_gradient(&outputs, self.network.num_actions())
                .0 as f32)
        }
    }

    /// A 1-input, 2-action linear network: H(x, 0) = 2x + 0.5, H(x, 1) = -x.
    fn tiny(config: LearnerConfig) -> Learner {
        let network = HNetwork::from_weights(1, &[(vec![2.0, -1.0], vec![0.5, 0.0])]).unwrap();
        // Bounds [-1, 1] make the normalisation the identity.
        Learner::with_network(
            config,
            vec![-1.0],
            vec![1.0],
            Normaliser::new(&[-1.0], &[1.0], vec![0], 0),
            network,
            ChaCha8Rng::seed_from_u64(1),
        )
        .unwrap()
    }

    /// [`tiny`] after `steps` recorded steps at x = 0.25, action 0, 0.1 s apart.
    fn tiny_after_steps(config: LearnerConfig, steps: usize) -> Learner {
        let mut learner = tiny(config);
        for i in 0..steps {
            learner.record_step(&[0.25], 0, i as f64 * 0.1).unwrap();
        }
        learner
    }

    fn window(h: f64, pairs: &[(f64, usize, f64)]) -> FeedbackWindow {
        FeedbackWindow {
            pairs: pairs
                .iter()
                .map(|&(x, action, weight)| CreditedPair {
                    obs: Observation::from_slice(&[x]),
                    action,
                    weight,
                    h,
                })
                .collect(),
        }
    }

    #[test]
    fn loss_of_a_fixed_tiny_network_matches_the_hand_worked_number() {
        // Without artificial states, pairs x = 0.25 (a 0) and x = -0.5 (a 1), c = 0.5, h = 1:
        // H = 1.0 and 0.5; 0.5 * (1 - 1)^2 + 0.5 * (0.5 - 1)^2 = 0.125.
        let mut learner = tiny(LearnerConfig::deep_tamer());
        let w = window(1.0, &[(0.25, 0, 0.5), (-0.5, 1, 0.5)]);
        let loss = learner.loss(&[&w]).unwrap();
        assert!((loss - 0.125).abs() < 1e-6, "{loss}");
        // Two windows: the mean per window, (0.125 + 0.5 * (1.0 - (-2))^2) / 2 = 2.3125.
        let w2 = window(-2.0, &[(0.25, 0, 0.5)]);
        let loss = learner.loss(&[&w, &w2]).unwrap();
        assert!((loss - 2.3125).abs() < 1e-5, "{loss}");
    }

    #[test]
    fn artificial_labels_with_the_target_network_follow_equation_4() {
        // c = 0 puts every artificial state on the real one, so the loss is exact:
        // x = 0.25, a = 0, h = -1, c_t = 1, k = 2, epsilon = 0.9 at N = 0.
        // H(s) = 1.0; label = 0.1 * 1.0 + 0.9 * (-1) = -0.8.
        // Loss = (1 + 1)^2 + 2 * (1 - (-0.8))^2 = 4 + 6.48 = 10.48.
        let mut config = LearnerConfig::nlp();
        config.noise.c = 0.0;
        config.noise.artificial_states = 2;
        let mut learner = tiny(config.clone());
        let w = window(-1.0, &[(0.25, 0, 1.0)]);
        let loss = learner.loss(&[&w]).unwrap();
        let expected = tuple_loss(1.0, 1.0, -1.0, &[(1.0, -0.8), (1.0, -0.8)]);
        assert!((expected - 10.48).abs() < 1e-12);
        assert!((f64::from(loss) - expected).abs() < 1e-5, "{loss}");
        // Without the target network the label is h itself: 4 + 2 * 4 = 12.
        config.target.enabled = false;
        let mut learner = tiny(config);
        let loss = learner.loss(&[&w]).unwrap();
        assert!((loss - 12.0).abs() < 1e-5, "{loss}");
    }

    #[test]
    fn epsilon_counts_training_steps_or_feedback_events_as_configured() {
        let run = |counts: DecayCounts| {
            let mut config = LearnerConfig::nlp();
            config.target.decay_counts = counts;
            let mut learner = tiny(config);
            // Ten steps, each replayed, and two feedback events: 12 training steps.
            for i in 0..10 {
                learner.record_step(&[0.1], 0, i as f64 * 0.1).unwrap();
                if i % 5 == 4 {
                    learner
                        .give_feedback(FeedbackEvent {
                            value: 1.0,
                            time: i as f64 * 0.1,
                        })
                        .unwrap();
                }
                learner.on_env_step().unwrap();
            }
            (learner.training_steps(), learner.epsilon())
        };
        let (steps, by_steps) = run(DecayCounts::TrainingSteps);
        let (_, by_events) = run(DecayCounts::FeedbackEvents);
        assert_eq!(
            steps,
            2 + 10 - 4,
            "two updates on feedback, replay from the first on"
        );
        assert_eq!(by_steps, epsilon(steps, 0.9, 0.05, 1000.0));
        assert_eq!(by_events, epsilon(2, 0.9, 0.05, 1000.0));
    }

    #[test]
    fn the_step_size_halves_after_learning_rate_decay_events_verdicts() {
        let run = |decay_events: f64, verdicts: usize| {
            let mut config = LearnerConfig::nlp();
            config.network.learning_rate = 0.004;
            config.network.learning_rate_decay_events = decay_events;
            let mut learner = tiny_after_steps(config, 3);
            for _ in 0..verdicts {
                learner
                    .give_feedback(FeedbackEvent {
                        value: 1.0,
                        time: 0.25,
                    })
                    .unwrap();
            }
            (learner.learning_rate(), learner.optimizer.learning_rate())
        };
        // After N events: 0.004 / (1 + N / 4); the optimizer stepped with it last.
        assert_eq!(run(4.0, 0), (0.004, 0.004));
        assert_eq!(run(4.0, 4), (0.002, 0.002));
        assert_eq!(run(4.0, 12), (0.001, 0.001));
        assert_eq!(run(0.0, 12), (0.004, 0.004), "0 keeps it constant");
    }

    #[test]
    fn trust_falls_with_each_verdict_h_disagrees_with_and_weighs_the_artificial_states() {
        // H(0.25, a 0) = 1.0 and a step size too small to change it: every "bad" disagrees.
        let mut config = LearnerConfig::nlp();
        config.network.learning_rate = 1e-12;
        config.noise.trust_verdicts = 4.0;
        let trust_after = |value: f64, verdicts: usize| {
            let mut learner = tiny_after_steps(config.clone(), 3);
            (0..verdicts)
                .map(|_| {
                    learner
                        .give_feedback(FeedbackEvent { value, time: 0.25 })
                        .unwrap();
                    learner.trust()
                })
                .collect::<Vec<_>>()
        };
        // Agreement 1 -> 0.75 -> 0.5625 -> 0.421875; trust = 2 * agreement - 1, floored at 0.
        assert_eq!(trust_after(-1.0, 3), vec![0.5, 0.125, 0.0]);
        assert_eq!(trust_after(1.0, 3), vec![1.0, 1.0, 1.0]);

        // c = 0 puts the k = 2 artificial states on the real one; target off, label h = -1:
        // loss = (1 + 1)^2 + trust * 2 * (1 + 1)^2, 12 at trust 1, 8 at trust 0.5.
        config.noise.c = 0.0;
        config.noise.artificial_states = 2;
        config.target.enabled = false;
        let mut learner = tiny(config.clone());
        let w = window(-1.0, &[(0.25, 0, 1.0)]);
        assert!((learner.loss(&[&w]).unwrap() - 12.0).abs() < 1e-5);
        learner.agreement = 0.75;
        assert!((learner.loss(&[&w]).unwrap() - 8.0).abs() < 1e-5);
        config.noise.trust_verdicts = 0.0;
        let mut trust_off = tiny(config);
        trust_off.agreement = 0.75;
        assert_eq!(trust_off.trust(), 1.0, "0 trusts every teacher fully");
    }

    #[test]
    fn feedback_trains_toward_its_value_and_credits_ten_pairs() {
        let mut config = LearnerConfig::nlp();
        config.replay.replay_every = 10;
        let mut learner = tiny_after_steps(config, 15);
        let before = learner.predict(&[0.25]).unwrap()[0];
        let mut report = None;
        for _ in 0..50 {
            report = Some(
                learner
                    .give_feedback(FeedbackEvent {
                        value: -2.0,
                        time: 1.45,
                    })
                    .unwrap(),
            );
        }
        let report = report.unwrap();
        assert_eq!(report.credited_pairs, 10);
        assert_eq!(report.training_steps, 50);
        let after = learner.predict(&[0.25]).unwrap()[0];
        assert!(after < before - 0.02, "{before} -> {after}");
        assert_eq!(learner.buffered_windows(), 50);
        // With replay_every = 10, replay runs every 10th environment step.
        let ran: Vec<bool> = (0..20)
            .map(|_| learner.on_env_step().unwrap().is_some())
            .collect();
        assert_eq!(ran.iter().filter(|r| **r).count(), 2);
        assert!(ran[9] && ran[19]);
    }

    #[test]
    fn contrast_trains_the_moves_not_taken_the_other_way() {
        // Ten pairs at x = 0.25, action 0, each c_t = 0.1; a verdict of +1 with contrast 0.5
        // also trains action 1 towards -1 / (2 - 1) = -1 with weight 0.05.
        // H(0.25, 0) = 1.0 and H(0.25, 1) = -0.25, so the loss is
        // 10 * 0.1 * (1 - 1)^2 + 10 * 0.05 * (-0.25 + 1)^2 = 0.28125.
        let mut config = LearnerConfig::deep_tamer();
        config.credit.contrast = 0.5;
        config.replay.update_on_feedback = false;
        let mut learner = tiny_after_steps(config, 15);
        let feedback = FeedbackEvent {
            value: 1.0,
            time: 1.45,
        };
        learner.give_feedback(feedback).unwrap();
        let window = learner.buffer.back().unwrap().clone();
        assert_eq!(window.pairs.len(), 20);
        let loss = learner.loss(&[&window]).unwrap();
        assert!((loss - 0.28125).abs() < 1e-6, "{loss}");
        // Without contrast only the move taken is trained: the loss is 0.
        let replay = learner.config.replay.clone();
        let mut learner = tiny_after_steps(
            LearnerConfig {
                replay,
                ..LearnerConfig::deep_tamer()
            },
            15,
        );
        learner.give_feedback(feedback).unwrap();
        let window = learner.buffer.back().unwrap().clone();
        assert_eq!(window.pairs.len(), 10);
        assert!(learner.loss(&[&window]).unwrap().abs() < 1e-6);
    }

    #[test]
    fn each_replay_runs_updates_per_replay_minibatch_updates() {
        let mut config = LearnerConfig::nlp();
        config.replay.updates_per_replay = 3;
        let mut learner = tiny_after_steps(config, 15);
        let before = learner
            .give_feedback(FeedbackEvent {
                value: 1.0,
                time: 1.45,
            })
            .unwrap()
            .training_steps;
        let report = learner.on_env_step().unwrap().unwrap();
        assert_eq!(report.training_steps, before + 3);
    }

    #[test]
    fn a_credit_window_never_spans_the_start_of_an_episode() {
        let feedback = |learner: &mut Learner, time: f64| {
            learner
                .give_feedback(FeedbackEvent { value: 1.0, time })
                .unwrap()
                .credited_pairs
        };
        let mut learner = tiny(LearnerConfig::deep_tamer());
        for i in 0..8 {
            learner.record_step(&[0.25], 0, i as f64 * 0.1).unwrap();
        }
        learner.start_episode().unwrap();
        // Until the next episode's first step is shown, the ended episode is on screen.
        assert_eq!(feedback(&mut learner, 0.85), 8);
        for i in 9..12 {
            learner.record_step(&[0.25], 0, i as f64 * 0.1).unwrap();
        }
        // Ten pairs are asked for; only the new episode's 3 are credited.
        assert_eq!(feedback(&mut learner, 1.15), 3);
        // A verdict from the old episode's time (speech scored late) credits the old
        // episode's pairs up to its time, none of the new one's.
        assert_eq!(feedback(&mut learner, 0.45), 5);
    }

    #[test]
    fn the_feedback_update_can_replay_windows_with_the_new_one() {
        // One credited pair per event and a negligible step size, so the network stays
        // H(x, 0) = 2x + 0.5, H(x, 1) = -x and each reported loss is worked by hand.
        let mut config = LearnerConfig::deep_tamer();
        config.credit.steps = 1;
        config.network.learning_rate = 1e-12;
        for (replayed, expected) in [(0, 1.0), (1, 5.0)] {
            config.replay.replayed_with_feedback = replayed;
            let mut learner = tiny(config.clone());
            // First event: H(0.25, 0) = 1 against h = -2, loss 9, trained alone either way.
            learner.record_step(&[0.25], 0, 0.0).unwrap();
            let first = learner.give_feedback(FeedbackEvent {
                value: -2.0,
                time: 0.05,
            });
            assert!((first.unwrap().loss.unwrap() - 9.0).abs() < 1e-5);
            // Second: H(-0.5, 1) = 0.5 against h = 1.5, loss 1 alone; with the first window
            // replayed beside it, the mean per window (9 + 1) / 2 = 5.
            learner.record_step(&[-0.5], 1, 0.1).unwrap();
            let second = learner.give_feedback(FeedbackEvent {
                value: 1.5,
                time: 0.15,
            });
            let loss = second.unwrap().loss.unwrap();
            assert!((loss - expected).abs() < 1e-5, "{replayed}: {loss}");
        }
    }

    #[test]
    fn the_network_sees_only_the_configured_inputs() {
        use tamer_env::{Environment, MountainCar};
        let env = MountainCar::default();
        let mut config = LearnerConfig::deep_tamer();
        config.network.inputs = vec!["velocity".into()];
        let learner = Learner::new(config.clone(), env.spec(), 3).unwrap();
        let at = |p: f64, v: f64| learner.predict(&[p, v]).unwrap();
        assert_eq!(at(-1.0, 0.01), at(0.5, 0.01), "position must not matter");
        assert_ne!(at(-1.0, 0.01), at(-1.0, -0.05), "velocity must matter");

        config.network.inputs = vec!["velocity".into(), "speed".into()];
        let unknown = Learner::new(config.clone(), env.spec(), 3).err().unwrap();
        assert_eq!(
            unknown.to_string(),
            "invalid learner configuration: network.inputs[1] is 'speed', which \
             mountain-car does not observe; choose from position, velocity"
        );
        config.network.inputs = vec!["velocity".into(), "velocity".into()];
        let repeated = Learner::new(config, env.spec(), 3).err().unwrap();
        assert!(
            repeated
                .to_string()
                .contains("network.inputs[1] repeats 'velocity'")
        );
    }

    #[test]
    fn fourier_features_widen_the_input_and_too_many_are_refused() {
        use tamer_env::{Environment, MountainCar, ReachArm};
        let mut config = LearnerConfig::deep_tamer();
        config.network.fourier_order = 3;
        // Two inputs and (3 + 1)^2 - 1 = 15 features.
        let car = Learner::new(config.clone(), MountainCar::default().spec(), 3).unwrap();
        assert_eq!(car.normaliser.width(), 17);
        assert!(
            car.predict(&[-0.5, 0.01])
                .unwrap()
                .iter()
                .all(|h| h.is_finite())
        );
        // The arm's twelve dimensions would give 4^12 - 1.
        let arm = ReachArm::new(Default::default()).unwrap();
        let refused = Learner::new(config, arm.spec(), 3).err().unwrap();
        assert_eq!(
            refused.to_string(),
            "invalid learner configuration: network.fourier_order is 3, which over 12 inputs \
             gives 16777215 features; at most 4096: lower the order or name fewer \
             network.inputs"
        );
    }

    #[test]
    fn nan_and_out_of_range_inputs_are_refused_before_the_network() {
        let mut learner = tiny(LearnerConfig::nlp());
        assert!(matches!(
            learner.record_step(&[f64::NAN], 0, 0.0),
            Err(LearnerError::NonFinite { .. })
        ));
        assert!(matches!(
            learner.record_step(&[0.1, 0.2], 0, 0.0),
            Err(LearnerError::ObservationDim { .. })
        ));
        assert!(matches!(
            learner.record_step(&[0.1], 2, 0.0),
            Err(LearnerError::ActionOutOfRange { .. })
        ));
        learner.record_step(&[0.1], 0, 1.0).unwrap();
        assert!(matches!(
            learner.record_step(&[0.1], 0, 0.5),
            Err(LearnerError::ClockWentBackwards { .. })
        ));
        let nan = learner.give_feedback(FeedbackEvent {
            value: f64::NAN,
            time: 1.0,
        });
        assert!(nan.unwrap_err().to_string().contains("feedback value"));
        assert!(matches!(
            learner.give_feedback(FeedbackEvent {
                value: 2.5,
                time: 1.0
            }),
            Err(LearnerError::FeedbackOutOfRange { .. })
        ));
        assert!(learner.greedy_action(&[f64::INFINITY]).is_err());
        assert_eq!(learner.training_steps(), 0);
    }

    #[test]
    fn greedy_action_is_the_argmax() {
        let learner = tiny(LearnerConfig::deep_tamer());
        // x = 0.5: H = (1.5, -0.5) -> 0; x = -0.5: H = (-0.5, 0.5) -> 1.
        assert_eq!(learner.greedy_action(&[0.5]).unwrap(), 0);
        assert_eq!(learner.greedy_action(&[-0.5]).unwrap(), 1);
    }

    #[test]
    fn evaluation_acts_on_the_weight_average_and_training_on_h() {
        let punish_action_1 = |learner: &mut Learner| {
            learner
                .give_feedback(FeedbackEvent {
                    value: -2.0,
                    time: 0.0,
                })
                .unwrap();
        };
        let average_at = |l: &Learner, x: f32| -> Vec<f32> {
            let input = l.network.batch(&[x]).unwrap();
            let out = l.average.as_ref().unwrap().forward(&input).unwrap();
            out.squeeze(0).unwrap().to_vec1().unwrap()
        };
        // The tiny network is linear in its weights, so after one update the half-and-half
        // average predicts the mean of H before and after it.
        let mut config = LearnerConfig::deep_tamer();
        config.evaluation_average_tau = 0.5;
        let mut learner = tiny(config.clone());
        learner.record_step(&[-0.5], 1, 0.0).unwrap();
        let before = learner.predict(&[-0.5]).unwrap();
        punish_action_1(&mut learner);
        let after = learner.predict(&[-0.5]).unwrap();
        let average = average_at(&learner, -0.5);
        for a in 0..2 {
            let mean = (before[a] + after[a]) / 2.0;
            assert!((f64::from(average[a]) - mean).abs() < 1e-6, "{average:?}");
        }

        // At x = -0.5, H = (-0.5, 0.5) picks action 1. Punishing it until H picks 0 leaves
        // an average that barely moves (tau = 1e-6) still on 1.
        config.evaluation_average_tau = 1e-6;
        config.network.learning_rate = 0.05;
        let mut learner = tiny(config);
        learner.record_step(&[-0.5], 1, 0.0).unwrap();
        for _ in 0..100 {
            punish_action_1(&mut learner);
        }
        assert_eq!(learner.act(&[-0.5]).unwrap(), 0);
        assert_eq!(learner.greedy_action(&[-0.5]).unwrap(), 1);
    }

    #[test]
    fn a_hard_target_copy_waits_for_copy_every_steps() {
        let mut config = LearnerConfig::nlp();
        config.target.update = TargetUpdate::Copy;
        config.target.copy_every = 3;
        let mut learner = tiny(config);
        learner.record_step(&[0.25], 0, 0.0).unwrap();
        let phi = |l: &Learner| {
            let x = l.network.batch(&[0.25]).unwrap();
            l.target
                .as_ref()
                .unwrap()
                .forward(&x)
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap()[0]
        };
        let start = phi(&learner);
        for step in 1..=3 {
            learner
                .give_feedback(FeedbackEvent {
                    value: 2.0,
                    time: 0.0,
                })
                .unwrap();
            let now = phi(&learner);
            if step < 3 {
                assert_eq!(now, start);
            } else {
                let theta = learner.predict(&[0.25]).unwrap()[0] as f32;
                assert!((now - theta).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn advice_credits_the_seconds_before_its_onset_when_credit_seconds_is_set() {
        let credited = |credit_seconds: f64| {
            let mut config = LearnerConfig::deep_tamer();
            config.advice.enabled = true;
            config.advice.credit_seconds = credit_seconds;
            let mut learner = tiny_after_steps(config, 40);
            let advice = AdviceEvent {
                action: 1,
                time: 3.95,
            };
            learner.give_advice(advice).unwrap().credited_pairs
        };
        // The feedback's window: the paper's 10 pairs.
        assert_eq!(credited(0.0), 10);
        // Two seconds of steps shown 0.1 s each: 20, or 21 with a part of one at the edge.
        assert!((20..=21).contains(&credited(2.0)), "{}", credited(2.0));
    }

    #[test]
    fn advice_is_followed_for_follow_steps_moves_and_trains_the_advised_action_above_the_rest() {
        let mut config = LearnerConfig::deep_tamer();
        config.advice.enabled = true;
        config.advice.follow_steps = 3;
        let mut learner = tiny(config);
        // H(0.25, 0) = 1.0 and H(0.25, 1) = -0.25: greedy takes action 0.
        learner.record_step(&[0.25], 0, 0.0).unwrap();
        let before = learner.predict(&[0.25]).unwrap();
        let report = learner
            .give_advice(AdviceEvent {
                action: 1,
                time: 0.0,
            })
            .unwrap();
        assert_eq!(report.credited_pairs, 1);
        assert_eq!(learner.buffered_windows(), 1);
        // One update towards -1 for action 0 and +1 for action 1.
        let after = learner.predict(&[0.25]).unwrap();
        assert!(
            after[0] < before[0] && after[1] > before[1],
            "{before:?} -> {after:?}"
        );
        let moves: Vec<usize> = (0..5).map(|_| learner.act(&[0.25]).unwrap()).collect();
        // Three advised moves, then H's own choice again (one small step left it at 0).
        assert_eq!(moves, [1, 1, 1, 0, 0]);
    }

    #[test]
    fn advice_stops_being_followed_once_the_state_has_moved_on() {
        let mut config = LearnerConfig::deep_tamer();
        config.advice.enabled = true;
        config.advice.follow_steps = 100;
        // Bounds [-1, 1]: a range of 2, so 0.1 is a move of 0.2 in x.
        config.advice.follow_radius = 0.1;
        let mut learner = tiny(config);
        learner.record_step(&[0.25], 0, 0.0).unwrap();
        learner
            .give_advice(AdviceEvent {
                action: 1,
                time: 0.0,
            })
            .unwrap();
        assert_eq!(learner.act(&[0.3]).unwrap(), 1, "moved 0.05 / 2");
        assert_eq!(learner.act(&[0.6]).unwrap(), 0, "moved 0.35 / 2 > 0.1");
        assert_eq!(learner.act(&[0.3]).unwrap(), 0, "the advice is over");
    }

    #[test]
    fn a_learner_without_advice_refuses_it_and_names_the_setting() {
        let mut learner = tiny(LearnerConfig::nlp());
        learner.record_step(&[0.25], 0, 0.0).unwrap();
        let err = learner
            .give_advice(AdviceEvent {
                action: 1,
                time: 0.0,
            })
            .unwrap_err();
        assert!(err.to_string().contains("advice.enabled"), "{err}");
        assert_eq!(learner.buffered_windows(), 0);
    }
}
