use thiserror::Error;

/// Why the learner refused a request. Every variant names what was wrong and where.
#[derive(Debug, Error)]
pub enum LearnerError {
    /// A hyperparameter is out of its valid range; `field` is its path in the
    /// protocol's `learner` section, e.g. `noise.c`.
    #[error("invalid learner configuration: {field} {reason}")]
    InvalidConfig { field: String, reason: String },
    /// A NaN or infinite number reached the learner; it never enters the network.
    #[error("{what} is not a finite number ({value}); the learner refuses it")]
    NonFinite { what: String, value: f64 },
    /// Feedback outside the paper's [-2, 2] scale.
    #[error("feedback value {value} is outside [-2, 2]")]
    FeedbackOutOfRange { value: f64 },
    /// An observation with the wrong number of dimensions.
    #[error("observation has {got} values but the environment has {expected} dimensions")]
    ObservationDim { expected: usize, got: usize },
    /// An action index the environment does not have.
    #[error("action {action} is out of range: the environment has {num_actions} actions")]
    ActionOutOfRange { action: usize, num_actions: usize },
    /// A step was recorded with a time earlier than the step before it.
    #[error(
        "step time {time} s is earlier than the previous step's {previous} s: the clock must not run backwards"
    )]
    ClockWentBackwards { time: f64, previous: f64 },
    /// The tensor library failed (a bug, not a user error).
    #[error("tensor computation failed")]
    Tensor(#[from] candle_core::Error),
}

impl LearnerError {
    pub(crate) fn invalid(field: &str, reason: impl Into<String>) -> Self {
        LearnerError::InvalidConfig {
            field: field.to_string(),
            reason: reason.into(),
        }
    }
}
