//! The learner's hyperparameters: the protocol file's `learner` section.
//!
//! Every field has a default (the `nlp` preset's value where the paper gives one), unknown
//! fields are refused, and [`LearnerConfig::validate`] names the offending field as
//! `section.field`, so a typo in a protocol fails loudly instead of training something else.

use crate::LearnerError;
use serde::{Deserialize, Serialize};
use tamer_env::EnvKind;

/// All hyperparameters of one learner.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnerConfig {
    /// The H network and its optimiser.
    pub network: NetworkConfig,
    /// Which recorded state-action pairs a feedback event is credited to.
    pub credit: CreditConfig,
    /// The feedback buffer and when it is replayed.
    pub replay: ReplayConfig,
    /// Hypersphere noise injection (paper Eq. 1).
    pub noise: NoiseConfig,
    /// The target network and the label mix for artificial states (paper Eq. 2-4).
    pub target: TargetConfig,
    /// Spoken advice ("go left") as policy shaping; off unless the condition takes advice.
    pub advice: AdviceConfig,
    /// Probability of a uniformly random action in [`crate::Learner::act`], for practice
    /// runs; 0 (the default) makes `act` greedy, as TAMER is.
    pub exploration_epsilon: f64,
    /// Evaluation acts on a running average of H's weights, updated after every training
    /// step as `avg <- tau * theta + (1 - tau) * avg` with this tau; 0 (the default)
    /// evaluates H itself.
    /// Training always acts on H, so the teacher judges the network they shape. Not in the
    /// paper: H swings from episode to episode as new feedback lands, and the average keeps
    /// the evaluated policy from being whichever swing the last update left.
    pub evaluation_average_tau: f64,
}

/// Policy shaping from advice (Griffith et al. 2013; Cederborg et al. 2015): the advised
/// action is taken for a while, and H learns it as good and the other actions as less good
/// at the states the advice was given in. Not in the paper.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdviceConfig {
    /// Whether the learner takes advice at all (the `nlp-advice` condition's preset).
    pub enabled: bool,
    /// Training moves the advised action is taken for after the advice arrives (0: advice
    /// only trains H).
    pub follow_steps: u32,
    /// Advice stops being followed once the state is this far from where it was given
    /// (Euclidean, each dimension divided by its range); 0 follows it for `follow_steps`
    /// whatever happens.
    pub follow_radius: f64,
    /// Seconds before the onset whose states the advice is credited to, uniformly: "go
    /// left" usually holds for a stretch, not only where a verdict would land. 0 (the
    /// default) credits the feedback's window (`credit`).
    pub credit_seconds: f64,
    /// The label H is trained towards for the advised action.
    pub advised_label: f64,
    /// The label H is trained towards for every other action at the same states.
    pub other_label: f64,
    /// Also train the advised action above the others at every state it was taken in
    /// while followed (one window when the advice ends): the teacher asked for it there,
    /// not only at the state they saw when they spoke.
    pub train_followed: bool,
}

impl Default for AdviceConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            follow_steps: 10,
            follow_radius: 0.0,
            credit_seconds: 0.0,
            advised_label: 1.0,
            other_label: -1.0,
            train_followed: true,
        }
    }
}

/// The MLP from normalised observation to one predicted feedback per action.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NetworkConfig {
    /// Widths of the hidden layers (ReLU); empty gives a linear model.
    pub hidden_layers: Vec<usize>,
    /// Adam's step size (the default, 3e-3, with a replay update every step, was chosen
    /// with the simulator).
    pub learning_rate: f64,
    /// Feedback events over which Adam's step size falls to half: after N events (verdicts
    /// and pieces of advice) it is `learning_rate / (1 + N / learning_rate_decay_events)`.
    /// A policy the teacher has reached is then nudged, not overturned, by the verdicts
    /// that follow it, while replay keeps training on every window so far. Counted in
    /// events, not updates: replay runs every step whether the teacher speaks or not.
    /// 0 (the default, the paper's) keeps the step size constant.
    pub learning_rate_decay_events: f64,
    /// Names of the observation dimensions the network sees, from the environment's spec
    /// (`tamer-lab env list`); empty means all of them. Feedback that depends on a few of
    /// the dimensions is learnt from fewer events when the network is not also shown the
    /// rest: see [`LearnerConfig::for_env`].
    pub inputs: Vec<String>,
    /// Also feeds the network the Fourier basis of this order over the inputs (Konidaris et
    /// al. 2011, the classic features for MountainCar): `cos(pi c . x)` for every vector `c`
    /// of whole numbers 0 to `order` but the zero one, `x` the inputs scaled to [0, 1].
    /// Each feature is one frequency over the whole state space, from which a small
    /// network draws a policy's boundaries with fewer verdicts than from the raw inputs.
    /// It suits few inputs: `(order + 1)^inputs - 1` features, at most
    /// [`MAX_FOURIER_FEATURES`]. 0 (the default, the paper's) feeds the inputs alone.
    pub fourier_order: u32,
}

/// The two credit-assignment windows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CreditWindow {
    /// The paper's: the last `steps` state-action pairs recorded at or before the
    /// feedback's time, each with weight `step_weight` (default `1 / steps`).
    Steps,
    /// Deep TAMER's: uniform over the interval `[t - max_delay, t - min_delay]` before
    /// the feedback at `t`; an experience's weight is the fraction of that interval its
    /// display time covers.
    Time,
}

/// How a feedback event is spread over the recent state-action pairs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CreditConfig {
    /// Which window to use.
    pub window: CreditWindow,
    /// Pairs in a `steps` window (paper: 10).
    pub steps: usize,
    /// Weight c_t of each pair in a `steps` window; `None` means uniform, `1 / steps`.
    pub step_weight: Option<f64>,
    /// Start of the `time` window before the feedback, seconds (Deep TAMER: 0.2). It may
    /// be negative: the window then reaches past the feedback's moment onto the step still
    /// on screen then, which is what a teacher who reacts at once judged.
    pub min_delay: f64,
    /// End of the `time` window before the feedback, seconds (Deep TAMER: 4).
    pub max_delay: f64,
    /// Replace this window by one fitted to the teacher once their reaction delay has been
    /// measured (in practice): see [`CreditConfig::fitted_to`]. The window above is used
    /// until then. People react at their own pace, and a window that misses it credits
    /// the wrong moves.
    pub fit_to_teacher: bool,
    /// Width, seconds, of the fitted `time` window, centred on the measured delay.
    pub fit_width: f64,
    /// How much a verdict on the move taken also trains the moves not taken: at each
    /// credited state, every other action is trained towards `-h / (actions - 1)` with
    /// this share of the pair's weight c_t. A person judges a move against what the agent
    /// could have done instead (feedback as an advantage, MacGlashan et al. 2017), so "good"
    /// also means "the others were worse", and a sparse verdict orders all the actions at
    /// its state instead of one. 0 (the default, the paper's) trains only the move taken.
    pub contrast: f64,
}

impl CreditConfig {
    /// The `time` window of `fit_width` seconds centred on a measured reaction `delay`:
    /// what a teacher's feedback at `t` most likely judged was on screen around
    /// `t - delay`. It is not cut at the feedback's moment: for a teacher who reacts
    /// within a step, the judged step is the one still on screen then (see
    /// [`crate::equations::time_credit`]), and a cut window would credit only the steps
    /// before it.
    pub fn fitted_to(&self, delay: f64) -> CreditConfig {
        let half = self.fit_width / 2.0;
        CreditConfig {
            window: CreditWindow::Time,
            min_delay: delay - half,
            max_delay: delay + half,
            fit_to_teacher: false,
            ..self.clone()
        }
    }
}

/// The feedback buffer (Deep TAMER's replay scheme).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReplayConfig {
    /// Train on each new feedback window as it arrives.
    pub update_on_feedback: bool,
    /// Windows drawn from the buffer to join each new window in that update; 0 (the
    /// default) trains on the new window alone, as Deep TAMER does.
    ///
    /// Adam's step does not shrink with the batch, so a lone window moves the network as
    /// far as a whole minibatch, and a wrong-signed verdict flips the policy near its
    /// state. With 31 the new window is one of 32, as in replay, which steadies the network
    /// against a wrong verdict but slows its answer to each right one: a sparse teacher
    /// needs the agent to answer each verdict at once. The presets keep 0 (RESULTS.md has
    /// the figures).
    pub replayed_with_feedback: usize,
    /// A minibatch update from the buffer every this many environment steps (default 1:
    /// a person gives far fewer labels than the network can learn from, so every step
    /// revisits them).
    pub replay_every: u32,
    /// Minibatch updates each time the buffer is replayed (default 1). More squeezes more
    /// out of the same few labels between two steps, at that many times the compute.
    pub updates_per_replay: u32,
    /// Feedback windows per minibatch.
    pub batch_size: usize,
    /// Windows kept; the oldest is dropped when it is full.
    pub capacity: usize,
}

/// How the standard deviation of the hypersphere follows the state (Eq. 1 is ambiguous).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseReading {
    /// The paper's prose, "a standard deviation proportional to the magnitude of the
    /// corresponding mean": sigma_i = c * |s_i|. The default.
    StdProportional,
    /// Eq. 1 as typeset, Sigma = Diag(c * s), read as a variance: sigma_i = sqrt(c * |s_i|).
    VarianceProportional,
}

/// Hypersphere noise injection (paper Section III-b, Eq. 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseConfig {
    /// k, artificial states per credited state; 0 turns noise injection off.
    pub artificial_states: usize,
    /// The scale c (paper: 0.1).
    pub c: f64,
    /// Which reading of Eq. 1's covariance to use.
    pub reading: NoiseReading,
    /// Floor on each dimension's standard deviation, as a fraction of that dimension's
    /// range, so that a coordinate at 0 still spreads (0 = the paper's, no floor).
    pub min_std_fraction: f64,
    /// Teacher trust (the paper's open question: artificial states multiply a novice's
    /// wrong verdicts). Over about this many verdicts the learner averages whether each
    /// new verdict's sign agrees with H's prediction for the judged moves before the
    /// update, starting from full agreement. Trust is `2 * agreement - 1`, floored at 0,
    /// and scales both the spread (c and the floor) and the loss weight of every
    /// artificial state: a teacher H agrees with no more than by chance trains as in Deep
    /// TAMER, a consistent one as in the paper. 0 (the default, the paper's) trusts
    /// every teacher fully.
    pub trust_verdicts: f64,
}

/// How the target network follows the trained one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetUpdate {
    /// phi <- tau * theta + (1 - tau) * phi after every training step.
    Soft,
    /// phi <- theta every `copy_every` training steps (Mnih et al.).
    Copy,
}

/// Where the target network is evaluated for an artificial state's label. Eq. 4 writes
/// the real state, and the simulator found it no worse than the other reading
/// (RESULTS.md), so it is the default.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetLabelAt {
    /// Eq. 4 as written: H_phi(s_t, a_t), at the credited real state. The default.
    RealState,
    /// The prose's reading ("feedback values also dependent on the artificial states
    /// themselves"): H_phi(s', a_t), at each artificial state.
    ArtificialState,
}

/// What Eq. 2's N counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DecayCounts {
    /// The paper's: "the total number of training steps taken thus far". With an update
    /// every environment step, epsilon decays with time, however few verdicts came.
    TrainingSteps,
    /// Feedback events received: epsilon decays as verdicts accumulate, so a sparse
    /// teacher's artificial states keep their verdict's label for as many verdicts as a
    /// dense one's.
    FeedbackEvents,
}

/// The target network (paper Section III-c, Eq. 2-4).
///
/// Once epsilon has decayed, each verdict's k artificial states are pulled towards the
/// target's old prediction with k times the weight of the verdict itself, which costs
/// sparse spoken feedback (RESULTS.md). The paper's nlp conditions use it; the tuned
/// presets do not ([`Condition::learner_preset`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetConfig {
    /// Use the target network in artificial states' labels; off, their label is h_t.
    pub enabled: bool,
    /// Soft update or periodic copy.
    pub update: TargetUpdate,
    /// Soft-update rate.
    pub tau: f64,
    /// Training steps between copies.
    pub copy_every: u64,
    /// epsilon at N = 0 (Eq. 2).
    pub eps_start: f64,
    /// epsilon as N grows without bound (Eq. 2).
    pub eps_end: f64,
    /// Steps of N over which epsilon decays by a factor e (Eq. 2).
    pub eps_decay: f64,
    /// What N counts.
    pub decay_counts: DecayCounts,
    /// Where H_phi is evaluated in the label.
    pub label_at: TargetLabelAt,
}

impl Default for NetworkConfig {
    fn default() -> Self {
        Self {
            hidden_layers: vec![64, 64],
            learning_rate: 3e-3,
            learning_rate_decay_events: 0.0,
            inputs: Vec::new(),
            fourier_order: 0,
        }
    }
}

impl Default for CreditConfig {
    fn default() -> Self {
        Self {
            window: CreditWindow::Steps,
            steps: 10,
            step_weight: None,
            min_delay: 0.2,
            max_delay: 4.0,
            fit_to_teacher: false,
            fit_width: 0.25,
            contrast: 0.0,
        }
    }
}

impl Default for ReplayConfig {
    fn default() -> Self {
        Self {
            update_on_feedback: true,
            replayed_with_feedback: 0,
            replay_every: 1,
            updates_per_replay: 1,
            batch_size: 32,
            capacity: 10_000,
        }
    }
}

impl Default for NoiseConfig {
    fn default() -> Self {
        Self {
            artificial_states: 10,
            c: 0.1,
            reading: NoiseReading::StdProportional,
            min_std_fraction: 0.0,
            trust_verdicts: 0.0,
        }
    }
}

impl Default for TargetConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            update: TargetUpdate::Soft,
            tau: 0.005,
            copy_every: 100,
            eps_start: 0.9,
            eps_end: 0.05,
            eps_decay: 1000.0,
            decay_counts: DecayCounts::TrainingSteps,
            label_at: TargetLabelAt::RealState,
        }
    }
}

impl Default for LearnerConfig {
    fn default() -> Self {
        Self::nlp()
    }
}

impl LearnerConfig {
    /// Baseline Deep TAMER as the paper ran it: no artificial states, no target network.
    pub fn deep_tamer() -> Self {
        let mut config = Self::nlp();
        config.noise.artificial_states = 0;
        config.target.enabled = false;
        config
    }

    /// The paper's language variant: artificial states and the target network both on.
    pub fn nlp() -> Self {
        Self {
            network: NetworkConfig::default(),
            credit: CreditConfig::default(),
            replay: ReplayConfig::default(),
            noise: NoiseConfig::default(),
            target: TargetConfig::default(),
            advice: AdviceConfig::default(),
            exploration_epsilon: 0.0,
            evaluation_average_tau: 0.0,
        }
    }

    /// This preset adapted to teaching `env`.
    ///
    /// In both, credit is fitted to the teacher (`credit.fit_to_teacher`): once practice has
    /// measured their reaction delay, a time window centred on it replaces the window
    /// below, 0.25 s wide for the car and 0.15 s for the arm. The paper's ten pairs at 10
    /// steps/s spread each verdict over a second, so even a teacher judging every step at
    /// once rarely solves MountainCar with them.
    ///
    /// In both, evaluation acts on a running average of H's weights
    /// (`evaluation_average_tau` 0.03, about the last 30 updates): H swings from episode to
    /// episode as feedback lands, and the policy left by the last update was a lottery.
    ///
    /// MountainCar otherwise keeps the paper's settings, greedy training moves included,
    /// with `credit.contrast` 1: each verdict also trains the two pushes not taken the other
    /// way, so a sparse verdict orders all three. (Random training moves once kept seeds off
    /// the -200 plateau; with contrast they cost the teacher's keys and buy speech nothing.)
    /// The arm keeps contrast 0: several of its seven moves are often about as good as each
    /// other, and "the others were worse" is then wrong. The arm's moves change from one
    /// step to the next, where the car's pushes last for many, so the paper's ten-pair
    /// window credits each verdict mostly to moves it was not about; with it not even a
    /// simulated teacher judging every step at once trains the arm. For the arm, at its 4
    /// steps/s pace:
    /// - credit uniform over the 0.25 s before the feedback (one step's display time) until
    ///   the delay is measured, so a prompt person's verdict lands mostly on the move it
    ///   judged; after that a fitted window of 0.15 s, narrower than one step, so that a
    ///   verdict trains the move it judged and not the next one, which at this pace is often
    ///   another;
    /// - half of the training moves random, so the verdicts cover moves the greedy policy
    ///   would not try yet;
    /// - the network sees only the goal's offset from the gripper, on which the verdicts
    ///   depend: shown the gripper's velocity as well, H learnt the moves from far more
    ///   verdicts, spoken ones most;
    /// - two hidden layers of 256 units rather than 64: from the same verdicts the wider H
    ///   learns the better policy, for the expert's keys, speech and advice alike;
    /// - advice (which matters only where it is taken) is not followed
    ///   (`advice.follow_steps` 0): each move shifts the gripper's target 5 cm, so ten
    ///   followed moves carry it half a metre past where "forward" was right, and
    ///   `train_followed` then teaches the advised move at every one of those states. It
    ///   trains H at the states of the 0.5 s before its onset (`advice.credit_seconds`): two
    ///   moves, the stretch "forward" was about.
    ///
    /// RESULTS.md has what each of these does for the simulated teachers. A partial protocol
    /// learner section is filled from the plain `nlp` preset, not from this one: give the
    /// condition's whole learner section.
    pub fn for_env(mut self, env: EnvKind) -> Self {
        self.credit.fit_to_teacher = true;
        self.evaluation_average_tau = 0.03;
        match env {
            EnvKind::MountainCar => self.credit.contrast = 1.0,
            EnvKind::Reach => {
                self.credit = CreditConfig {
                    window: CreditWindow::Time,
                    min_delay: 0.0,
                    max_delay: 0.25,
                    fit_to_teacher: true,
                    fit_width: 0.15,
                    ..CreditConfig::default()
                };
                self.exploration_epsilon = 0.5;
                self.advice.follow_steps = 0;
                self.advice.credit_seconds = 0.5;
                self.network.inputs = ["goal_dx", "goal_dy", "goal_dz"].map(String::from).to_vec();
                self.network.hidden_layers = vec![256, 256];
            }
        }
        self
    }

    /// Checks every field; the error names the first bad one as `section.field`.
    pub fn validate(&self) -> Result<(), LearnerError> {
        let n = &self.network;
        if let Some(i) = n.hidden_layers.iter().position(|&w| w == 0) {
            return Err(LearnerError::invalid(
                &format!("network.hidden_layers[{i}]"),
                "is 0; every hidden layer needs at least one unit",
            ));
        }
        if n.hidden_layers.len() > MAX_HIDDEN_LAYERS {
            return Err(LearnerError::invalid(
                "network.hidden_layers",
                format!(
                    "has {} layers; at most {MAX_HIDDEN_LAYERS} train between two steps",
                    n.hidden_layers.len()
                ),
            ));
        }
        if let Some(i) = n.hidden_layers.iter().position(|&w| w > MAX_HIDDEN_WIDTH) {
            return Err(LearnerError::invalid(
                &format!("network.hidden_layers[{i}]"),
                format!(
                    "is {}; at most {MAX_HIDDEN_WIDTH} units per layer (a typo's extra digits \
                     would make an update outlast the step it belongs to)",
                    n.hidden_layers[i]
                ),
            ));
        }
        at_most(
            "network.fourier_order",
            n.fourier_order as usize,
            MAX_FOURIER_ORDER,
        )?;
        positive("network.learning_rate", n.learning_rate)?;
        non_negative(
            "network.learning_rate_decay_events",
            n.learning_rate_decay_events,
        )?;

        let c = &self.credit;
        if c.steps == 0 {
            return Err(LearnerError::invalid(
                "credit.steps",
                "is 0; the window must hold at least one state-action pair",
            ));
        }
        at_most("credit.steps", c.steps, MAX_CREDIT_STEPS)?;
        if let Some(w) = c.step_weight {
            positive("credit.step_weight", w)?;
        }
        finite("credit.min_delay", c.min_delay)?;
        positive("credit.max_delay", c.max_delay)?;
        if c.max_delay <= c.min_delay {
            return Err(LearnerError::invalid(
                "credit.max_delay",
                format!(
                    "is {} but must exceed credit.min_delay {}",
                    c.max_delay, c.min_delay
                ),
            ));
        }

        positive("credit.fit_width", c.fit_width)?;
        unit_interval("credit.contrast", c.contrast)?;

        let r = &self.replay;
        if r.replay_every == 0 {
            return Err(LearnerError::invalid(
                "replay.replay_every",
                "is 0; use at least 1 environment step",
            ));
        }
        if r.updates_per_replay == 0 {
            return Err(LearnerError::invalid(
                "replay.updates_per_replay",
                "is 0; use at least 1 (replay_every spaces the replays out instead)",
            ));
        }
        at_most(
            "replay.updates_per_replay",
            r.updates_per_replay as usize,
            MAX_UPDATES_PER_REPLAY,
        )?;
        if r.batch_size == 0 {
            return Err(LearnerError::invalid(
                "replay.batch_size",
                "is 0; use at least 1",
            ));
        }
        at_most("replay.batch_size", r.batch_size, MAX_BATCH_SIZE)?;
        at_most("replay.capacity", r.capacity, MAX_REPLAY_CAPACITY)?;
        if r.capacity < r.batch_size {
            return Err(LearnerError::invalid(
                "replay.capacity",
                format!(
                    "is {} but must be at least replay.batch_size {}",
                    r.capacity, r.batch_size
                ),
            ));
        }

        let z = &self.noise;
        non_negative("noise.c", z.c)?;
        at_most(
            "noise.artificial_states",
            z.artificial_states,
            MAX_ARTIFICIAL_STATES,
        )?;
        unit_interval("noise.min_std_fraction", z.min_std_fraction)?;
        non_negative("noise.trust_verdicts", z.trust_verdicts)?;

        let t = &self.target;
        if !(t.tau > 0.0 && t.tau <= 1.0) {
            return Err(LearnerError::invalid(
                "target.tau",
                format!("is {}; it must lie in (0, 1]", t.tau),
            ));
        }
        if t.copy_every == 0 {
            return Err(LearnerError::invalid(
                "target.copy_every",
                "is 0; use at least 1",
            ));
        }
        unit_interval("target.eps_start", t.eps_start)?;
        unit_interval("target.eps_end", t.eps_end)?;
        if t.eps_start < t.eps_end {
            return Err(LearnerError::invalid(
                "target.eps_start",
                format!(
                    "is {} but must not be below target.eps_end {} (epsilon decays)",
                    t.eps_start, t.eps_end
                ),
            ));
        }
        positive("target.eps_decay", t.eps_decay)?;
        let a = &self.advice;
        non_negative("advice.follow_radius", a.follow_radius)?;
        non_negative("advice.credit_seconds", a.credit_seconds)?;
        for (field, label) in [
            ("advice.advised_label", a.advised_label),
            ("advice.other_label", a.other_label),
        ] {
            if !(-2.0..=2.0).contains(&label) {
                return Err(LearnerError::invalid(
                    field,
                    format!("is {label}; it must lie in [-2, 2], the feedback scale"),
                ));
            }
        }
        if a.advised_label <= a.other_label {
            return Err(LearnerError::invalid(
                "advice.advised_label",
                format!(
                    "is {} but must exceed advice.other_label {}: the advised action is the better one",
                    a.advised_label, a.other_label
                ),
            ));
        }
        unit_interval("exploration_epsilon", self.exploration_epsilon)?;
        unit_interval("evaluation_average_tau", self.evaluation_average_tau)
    }
}

// Upper bounds on sizes, so that a typo in a protocol (an extra digit or three) is refused at
// load with the field's name rather than exhausting memory or stalling the session when the
// learner is built. Each is far above any setting that trains in a session's time.

/// Hidden layers per network.
pub const MAX_HIDDEN_LAYERS: usize = 16;
/// Units per hidden layer.
pub const MAX_HIDDEN_WIDTH: usize = 4096;
/// State-action pairs in the credit window (100 s of steps at 10 Hz).
pub const MAX_CREDIT_STEPS: usize = 1000;
/// Samples per replay update.
pub const MAX_BATCH_SIZE: usize = 4096;
/// Minibatch updates per replay (each costs a step's worth of training).
pub const MAX_UPDATES_PER_REPLAY: usize = 64;
/// Feedback samples kept for replay (a whole study's feedback fits many times over).
pub const MAX_REPLAY_CAPACITY: usize = 1_000_000;
/// Artificial states per credited state (Eq. 1's k).
pub const MAX_ARTIFICIAL_STATES: usize = 1000;
/// Order of the Fourier basis (`network.fourier_order`).
pub const MAX_FOURIER_ORDER: usize = 16;
/// Fourier features fed to the network, checked against the inputs when a learner is built.
pub const MAX_FOURIER_FEATURES: usize = 4096;

/// Refuses `value` above `max`, naming `field`.
fn at_most(field: &str, value: usize, max: usize) -> Result<(), LearnerError> {
    if value > max {
        return Err(LearnerError::invalid(
            field,
            format!("is {value}; at most {max} (see tamer_learner::config's MAX_ constants)"),
        ));
    }
    Ok(())
}

fn positive(field: &str, value: f64) -> Result<(), LearnerError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(LearnerError::invalid(
            field,
            format!("is {value}; it must be a positive number"),
        ))
    }
}

fn non_negative(field: &str, value: f64) -> Result<(), LearnerError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(LearnerError::invalid(
            field,
            format!("is {value}; it must be a number >= 0"),
        ))
    }
}

fn finite(field: &str, value: f64) -> Result<(), LearnerError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(LearnerError::invalid(
            field,
            format!("is {value}; it must be a number"),
        ))
    }
}

fn unit_interval(field: &str, value: f64) -> Result<(), LearnerError> {
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(LearnerError::invalid(
            field,
            format!("is {value}; it must lie in [0, 1]"),
        ))
    }
}

/// Which defaults a study's condition learners start from: a protocol's `learner_presets`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LearnerPresets {
    /// The tuned study ([`Condition::learner_preset`]): credit fitted to the teacher's
    /// measured delay, evaluation on H's weight average, for MountainCar contrast, and for
    /// the arm random training moves and the inputs and window it needs. Departs from the
    /// paper on purpose.
    #[default]
    Tuned,
    /// The paper as written ([`Condition::paper_learner`]): uniform credit over the 10
    /// previous pairs, greedy moves, evaluation on H itself.
    Paper,
}

/// The study's four conditions, by their CLI and protocol names.
///
/// The pause variants share their twin's learner; pausing is the study engine's business.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Condition {
    DeepTamer,
    DeepTamerPauses,
    Nlp,
    NlpPauses,
    /// Language with advice: evaluative speech as in `nlp`, and spoken advice ("go left")
    /// as policy shaping. Not in the paper.
    NlpAdvice,
}

impl Condition {
    /// The paper's four conditions, in its numbering.
    pub const PAPER: [Condition; 4] = [
        Condition::DeepTamer,
        Condition::DeepTamerPauses,
        Condition::Nlp,
        Condition::NlpPauses,
    ];

    /// Every condition a protocol may use: the paper's four, then language with advice.
    pub const ALL: [Condition; 5] = [
        Condition::DeepTamer,
        Condition::DeepTamerPauses,
        Condition::Nlp,
        Condition::NlpPauses,
        Condition::NlpAdvice,
    ];

    /// The CLI and protocol name.
    pub fn id(self) -> &'static str {
        match self {
            Condition::DeepTamer => "deep-tamer",
            Condition::DeepTamerPauses => "deep-tamer-pauses",
            Condition::Nlp => "nlp",
            Condition::NlpPauses => "nlp-pauses",
            Condition::NlpAdvice => "nlp-advice",
        }
    }

    /// The tuned study's learner for teaching `env`: [`Condition::paper_learner`] with
    /// what [`LearnerConfig::for_env`] adds for the task.
    ///
    /// The spoken conditions keep the artificial states but drop the target network: once
    /// epsilon has decayed it trains each verdict's artificial states towards H's old
    /// prediction instead of the verdict, and a spoken teacher gives too few verdicts to
    /// outweigh that (RESULTS.md, issue 20; on the arm its cost is measured for advice, and
    /// evaluative speech learns as much without it). On MountainCar `nlp-advice` also drops
    /// the artificial states: they copy each advice label ("push left here, not the
    /// others") onto noisy neighbours, across the line where the best action changes, and
    /// without them the same advice solves more seeds (RESULTS.md, issue 21). It keeps
    /// `credit.contrast` 0: with advice already ordering the actions, contrast bought
    /// nothing measurable there.
    pub fn learner_preset(self, env: EnvKind) -> LearnerConfig {
        let mut config = self.paper_learner().for_env(env);
        config.target.enabled = false;
        if env == EnvKind::MountainCar && self == Condition::NlpAdvice {
            config.noise.artificial_states = 0;
            config.credit.contrast = 0.0;
        }
        config
    }

    /// The tuned study's learner for practising with this condition on `env`: its
    /// [`Condition::learner_preset`], with a tenth of the moves random on MountainCar.
    /// Practice's learner is thrown away; practice is there to measure the teacher's
    /// reaction delay. Random moves vary what the teacher judges, so the delay fitted to
    /// the verdicts is steadier (RESULTS.md, issue 20, "Random moves in practice only").
    /// The arm's preset already makes half its moves at random.
    pub fn practice_preset(self, env: EnvKind) -> LearnerConfig {
        let mut config = self.learner_preset(env);
        if env == EnvKind::MountainCar {
            config.exploration_epsilon = 0.1;
        }
        config
    }

    /// The paper's learner for this condition, the same on every task: the paper adds
    /// artificial states and the target network only in the NLP conditions, "to match the
    /// original Deep TAMER paper exactly as our baseline" (Section IV). `nlp-advice`, not in
    /// the paper, is its NLP learner with advice taken.
    pub fn paper_learner(self) -> LearnerConfig {
        match self {
            Condition::DeepTamer | Condition::DeepTamerPauses => LearnerConfig::deep_tamer(),
            Condition::Nlp | Condition::NlpPauses => LearnerConfig::nlp(),
            Condition::NlpAdvice => {
                let mut config = LearnerConfig::nlp();
                config.advice.enabled = true;
                config
            }
        }
    }

    /// This condition's learner from the given family of presets.
    pub fn learner_from(self, presets: LearnerPresets, env: EnvKind) -> LearnerConfig {
        match presets {
            LearnerPresets::Tuned => self.learner_preset(env),
            LearnerPresets::Paper => self.paper_learner(),
        }
    }

    /// The learner practice with this condition trains, from the given family of presets:
    /// the paper's practice trains the condition's own learner.
    pub fn practice_learner_from(self, presets: LearnerPresets, env: EnvKind) -> LearnerConfig {
        match presets {
            LearnerPresets::Tuned => self.practice_preset(env),
            LearnerPresets::Paper => self.paper_learner(),
        }
    }

    /// Whether the simulation pauses for feedback in this condition.
    pub fn pauses(self) -> bool {
        matches!(self, Condition::DeepTamerPauses | Condition::NlpPauses)
    }

    /// Whether the teacher speaks (language model) rather than presses keys.
    pub fn spoken(self) -> bool {
        matches!(
            self,
            Condition::Nlp | Condition::NlpPauses | Condition::NlpAdvice
        )
    }
}

impl std::str::FromStr for Condition {
    type Err = String;
    fn from_str(name: &str) -> Result<Self, String> {
        Condition::ALL
            .into_iter()
            .find(|c| c.id() == name)
            .ok_or_else(|| {
                format!(
                    "unknown condition '{name}': choose one of {}",
                    Condition::ALL.map(Condition::id).join(", ")
                )
            })
    }
}

impl std::fmt::Display for Condition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.id())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field_of(config: &LearnerConfig) -> String {
        match config.validate() {
            Err(LearnerError::InvalidConfig { field, .. }) => field,
            other => panic!("expected an invalid-config error, got {other:?}"),
        }
    }

    #[test]
    fn presets_are_valid_and_differ_only_in_the_papers_additions() {
        let base = LearnerConfig::deep_tamer();
        let nlp = LearnerConfig::nlp();
        base.validate().unwrap();
        nlp.validate().unwrap();
        assert_eq!(base.noise.artificial_states, 0);
        assert!(!base.target.enabled);
        assert_eq!(nlp.noise.artificial_states, 10);
        assert!(nlp.target.enabled);
        assert_eq!(nlp.noise.c, 0.1);
        assert_eq!(nlp.credit.steps, 10);
        let mc = EnvKind::MountainCar;
        assert_eq!(
            Condition::DeepTamerPauses.learner_preset(mc),
            Condition::DeepTamer.learner_preset(mc)
        );
        let mut car = Condition::NlpPauses.learner_preset(mc);
        assert!(car.credit.fit_to_teacher);
        assert_eq!(car.exploration_epsilon, 0.0);
        assert_eq!(car.evaluation_average_tau, 0.03);
        assert_eq!(car.credit.contrast, 1.0);
        assert!(!car.target.enabled);
        car.credit.fit_to_teacher = false;
        car.credit.contrast = 0.0;
        car.target.enabled = true;
        car.evaluation_average_tau = 0.0;
        assert_eq!(car, nlp);
    }

    #[test]
    fn practice_moves_at_random_a_tenth_of_the_time_on_mountain_car_only() {
        let mc = EnvKind::MountainCar;
        let mut practice = Condition::DeepTamer.practice_preset(mc);
        assert_eq!(practice.exploration_epsilon, 0.1);
        practice.validate().unwrap();
        practice.exploration_epsilon = 0.0;
        assert_eq!(practice, Condition::DeepTamer.learner_preset(mc));
        let arm = EnvKind::Reach;
        assert_eq!(
            Condition::DeepTamer.practice_preset(arm),
            Condition::DeepTamer.learner_preset(arm)
        );
        assert_eq!(
            Condition::Nlp.practice_learner_from(LearnerPresets::Paper, mc),
            LearnerConfig::nlp()
        );
    }

    #[test]
    fn a_fitted_window_is_centred_on_the_delay_even_past_the_feedback() {
        let credit = CreditConfig::default();
        assert_eq!(credit.fit_width, 0.25);
        let fitted = credit.fitted_to(0.5);
        assert_eq!(fitted.window, CreditWindow::Time);
        assert_eq!((fitted.min_delay, fitted.max_delay), (0.375, 0.625));
        assert!(!fitted.fit_to_teacher, "a fitted window is final");
        // A teacher reacting within 0.1 s: the window reaches 0.025 s past the feedback.
        let early = credit.fitted_to(0.1);
        assert!((early.min_delay + 0.025).abs() < 1e-12);
        assert!((early.max_delay - 0.225).abs() < 1e-12);
        let mut config = LearnerConfig::nlp();
        config.credit = early;
        config.validate().unwrap();
    }

    #[test]
    fn the_arm_preset_changes_credit_exploration_inputs_width_following_and_the_target_only() {
        let arm = Condition::Nlp.learner_preset(EnvKind::Reach);
        arm.validate().unwrap();
        assert_eq!(arm.credit.window, CreditWindow::Time);
        assert_eq!((arm.credit.min_delay, arm.credit.max_delay), (0.0, 0.25));
        assert_eq!(arm.credit.fit_width, 0.15);
        assert_eq!(arm.exploration_epsilon, 0.5);
        assert_eq!(arm.network.inputs, ["goal_dx", "goal_dy", "goal_dz"]);
        assert_eq!(arm.network.hidden_layers, [256, 256]);
        let mut back = arm.clone();
        assert!(arm.credit.fit_to_teacher);
        back.credit = CreditConfig::default();
        back.exploration_epsilon = 0.0;
        back.evaluation_average_tau = 0.0;
        back.network.inputs.clear();
        back.network.hidden_layers = vec![64, 64];
        assert!(!arm.target.enabled);
        back.target.enabled = true;
        assert_eq!(
            (arm.advice.follow_steps, arm.advice.credit_seconds),
            (0, 0.5)
        );
        back.advice = AdviceConfig::default();
        assert_eq!(back, LearnerConfig::nlp());
        let base = Condition::DeepTamer.learner_preset(EnvKind::Reach);
        assert_eq!(base.noise.artificial_states, 0);
        assert_eq!(base.credit, arm.credit);
        let advising = Condition::NlpAdvice.learner_preset(EnvKind::Reach);
        assert!(advising.advice.enabled);
        assert_eq!(advising.advice.follow_steps, 0);
        assert!(!advising.target.enabled);
        assert_eq!(Condition::NlpPauses.learner_preset(EnvKind::Reach), arm);
        let car = Condition::NlpAdvice.learner_preset(EnvKind::MountainCar);
        assert_eq!(
            (car.advice.follow_steps, car.advice.credit_seconds),
            (10, 0.0)
        );
    }

    /// A config edit that breaks one field, and the field the error must name.
    type BrokenField = (fn(&mut LearnerConfig), &'static str);

    #[test]
    fn bad_hyperparameters_are_rejected_naming_the_field() {
        let cases: Vec<BrokenField> = vec![
            (|c| c.noise.c = -0.1, "noise.c"),
            (|c| c.noise.c = f64::NAN, "noise.c"),
            (|c| c.credit.steps = 0, "credit.steps"),
            (|c| c.target.eps_start = 0.01, "target.eps_start"),
            (|c| c.target.eps_decay = 0.0, "target.eps_decay"),
            (|c| c.target.tau = 0.0, "target.tau"),
            (|c| c.network.learning_rate = -1.0, "network.learning_rate"),
            (
                |c| c.network.learning_rate_decay_events = -1.0,
                "network.learning_rate_decay_events",
            ),
            (
                |c| c.network.hidden_layers = vec![8, 0],
                "network.hidden_layers[1]",
            ),
            (|c| c.replay.batch_size = 0, "replay.batch_size"),
            (|c| c.replay.replay_every = 0, "replay.replay_every"),
            (
                |c| c.replay.updates_per_replay = 0,
                "replay.updates_per_replay",
            ),
            (
                |c| c.replay.updates_per_replay = 65,
                "replay.updates_per_replay",
            ),
            (|c| c.credit.max_delay = 0.1, "credit.max_delay"),
            (|c| c.credit.min_delay = f64::NAN, "credit.min_delay"),
            (
                |c| {
                    c.credit.min_delay = -0.5;
                    c.credit.max_delay = 0.0
                },
                "credit.max_delay",
            ),
            (|c| c.noise.min_std_fraction = 2.0, "noise.min_std_fraction"),
            (|c| c.noise.trust_verdicts = -3.0, "noise.trust_verdicts"),
            (|c| c.exploration_epsilon = 1.5, "exploration_epsilon"),
            (|c| c.credit.fit_width = 0.0, "credit.fit_width"),
            (
                |c| c.evaluation_average_tau = -0.5,
                "evaluation_average_tau",
            ),
            (|c| c.advice.follow_radius = -1.0, "advice.follow_radius"),
            (
                |c| c.advice.credit_seconds = f64::NAN,
                "advice.credit_seconds",
            ),
            (|c| c.advice.advised_label = 3.0, "advice.advised_label"),
            (|c| c.advice.other_label = 1.0, "advice.advised_label"),
            (
                |c| c.network.hidden_layers = vec![64, 6_400_000],
                "network.hidden_layers[1]",
            ),
            (
                |c| c.network.hidden_layers = vec![8; 17],
                "network.hidden_layers",
            ),
            (|c| c.credit.steps = 1001, "credit.steps"),
            (|c| c.network.fourier_order = 17, "network.fourier_order"),
            (|c| c.replay.batch_size = 4097, "replay.batch_size"),
            (|c| c.replay.capacity = 1_000_001, "replay.capacity"),
            (
                |c| c.noise.artificial_states = 1001,
                "noise.artificial_states",
            ),
        ];
        for (break_it, field) in cases {
            let mut config = LearnerConfig::nlp();
            break_it(&mut config);
            assert_eq!(field_of(&config), field);
        }
    }

    #[test]
    fn the_protocol_section_deserialises_with_defaults_and_refuses_typos() {
        let config: LearnerConfig = serde_json::from_str(
            r#"{"noise": {"artificial_states": 4, "reading": "variance_proportional"},
                "credit": {"window": "time"}}"#,
        )
        .unwrap();
        assert_eq!(config.noise.artificial_states, 4);
        assert_eq!(config.noise.reading, NoiseReading::VarianceProportional);
        assert_eq!(config.noise.c, 0.1);
        assert_eq!(config.credit.window, CreditWindow::Time);
        assert_eq!(config.target, TargetConfig::default());
        let typo = serde_json::from_str::<LearnerConfig>(r#"{"noise": {"cc": 0.2}}"#);
        assert!(typo.unwrap_err().to_string().contains("unknown field `cc`"));
    }

    #[test]
    fn condition_names_round_trip() {
        for c in Condition::ALL {
            assert_eq!(c.id().parse::<Condition>().unwrap(), c);
        }
        assert!(
            "tamer"
                .parse::<Condition>()
                .unwrap_err()
                .contains("nlp-pauses")
        );
    }
}
