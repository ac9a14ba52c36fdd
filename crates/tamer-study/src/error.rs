//! What can go wrong in a study session; each error names the file, field or input at fault.
//! An error with a cause returns it from `source()` and leaves its text out of its own
//! message, so a printed chain (anyhow's `{:#}`) says each reason once.
use std::path::{Path, PathBuf};

/// Errors of the study engine.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A file or folder could not be read or written.
    #[error("{}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// The protocol file is not valid JSON, has an unknown field or a value of the wrong type.
    #[error(
        "{file}: field `{field}`: {message}; fix the file (the schema is in crates/tamer-study/src/lib.rs)"
    )]
    ProtocolParse {
        /// The protocol file.
        file: String,
        /// The field path, e.g. `conditions[1].learner.noise`.
        field: String,
        /// The parser's message (for an unknown field it lists the allowed ones).
        message: String,
    },
    /// A protocol value is out of range.
    #[error("{file}: field `{field}`: allowed: {allowed}")]
    InvalidProtocol {
        /// The protocol file.
        file: String,
        /// The field path.
        field: String,
        /// What the field may hold.
        allowed: String,
    },
    /// A participant id without a number, or with characters unfit for a folder name.
    #[error(
        "participant id '{id}' must be letters, digits, '-' or '_' ending in a number > 0, e.g. P07"
    )]
    BadParticipant {
        /// The id given.
        id: String,
    },
    /// The participant already has a session log and resuming was not asked for.
    #[error("participant {participant} already has a session log at {}; give a new participant id, or resume that session", path.display())]
    ParticipantExists {
        /// The participant id.
        participant: String,
        /// The existing log.
        path: PathBuf,
    },
    /// Another writer (a running session, in this or another process) has the log open.
    #[error(
        "{}: the session log is in use by {}; wait for that session to end or close it, then try again",
        path.display(),
        pid.map_or_else(|| "another process".to_owned(), |pid| format!("process {pid}"))
    )]
    LogInUse {
        /// The log file.
        path: PathBuf,
        /// The process holding the lock, when it had written its pid.
        pid: Option<u32>,
    },
    /// Another participant id of the protocol has the same number (and so the same order).
    #[error(
        "participant id '{participant}' has number {number}, which participant '{other}' already has ({}); they would get the same condition order: resume '{other}', or give an id with an unused number",
        path.display()
    )]
    NumberTaken {
        /// The id given.
        participant: String,
        /// Its number.
        number: u32,
        /// The id that has that number already.
        other: String,
        /// That participant's log.
        path: PathBuf,
    },
    /// Resuming was asked for but there is no log.
    #[error("no session log to resume at {}", path.display())]
    NothingToResume {
        /// Where the log was expected.
        path: PathBuf,
    },
    /// The session in the log already ended (finished, declined or aborted).
    #[error("{}: this session has already ended; start a new participant id instead", path.display())]
    SessionEnded {
        /// The log file.
        path: PathBuf,
    },
    /// A complete line of the log is not a valid event (a torn last line is reported, not an error).
    #[error("{}: line {line}: not a study event ({message}); the log was edited or is damaged", path.display())]
    CorruptLog {
        /// The log file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The parser's message.
        message: String,
    },
    /// The protocol file changed since the session started.
    #[error(
        "{}: the session started on a different version of {file} (SHA-256 {was}, now {now}); \
         resuming would train and evaluate on other settings than the session began with. \
         Restore the protocol file, or continue on the new one with `tamer-lab study resume \
         --accept-protocol-change` (the change is logged)",
        path.display()
    )]
    ProtocolChanged {
        /// The log file.
        path: PathBuf,
        /// The protocol file.
        file: String,
        /// SHA-256 of the text in the log.
        was: String,
        /// SHA-256 of the file now.
        now: String,
    },
    /// The log belongs to another protocol or participant.
    #[error("{}: the log is for protocol '{found_protocol}', participant '{found_participant}', not '{protocol}', '{participant}'", path.display())]
    LogMismatch {
        /// The log file.
        path: PathBuf,
        /// The protocol asked for.
        protocol: String,
        /// The participant asked for.
        participant: String,
        /// The protocol in the log.
        found_protocol: String,
        /// The participant in the log.
        found_participant: String,
    },
    /// An export without recordings was asked for in a folder that holds an earlier
    /// export's recordings: the folder would look shareable and still hold voices.
    #[error(
        "{}: an earlier export's recordings are there; an export without recordings must not \
         sit beside them: remove that folder or choose another --out",
        path.display()
    )]
    RecordingsInExport {
        /// The export's `audio` folder.
        path: PathBuf,
    },
    /// There is no data of that participant to delete.
    #[error("no data of participant '{participant}' at {}", path.display())]
    NoParticipantData {
        /// The participant id.
        participant: String,
        /// Their folder, where it was looked for.
        path: PathBuf,
    },
    /// A questionnaire file or a submitted form was refused.
    #[error(transparent)]
    Questionnaire(#[from] tamer_questionnaires::QuestionnaireError),
    /// The learner refused a request (a bug or a bad protocol value).
    #[error(transparent)]
    Learner(#[from] tamer_learner::LearnerError),
    /// The environment refused a request.
    #[error(transparent)]
    Env(#[from] tamer_env::EnvError),
    /// The training loop stopped (the learner or the environment refused an input).
    #[error(transparent)]
    Training(#[from] tamer_training::TrainingError),
}

impl StudyError {
    /// A [`StudyError::Io`] at `path`, for `map_err`:
    /// `std::fs::remove_file(p).map_err(StudyError::io(p))`.
    pub(crate) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> StudyError + use<> {
        let path = path.to_owned();
        move |source| StudyError::Io { path, source }
    }
}
