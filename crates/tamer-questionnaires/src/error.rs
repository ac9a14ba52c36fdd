//! What can go wrong when loading an instrument file or checking and scoring a filled-in form.
use std::fmt;
use std::path::PathBuf;

/// Errors of this crate. Each names the file (or instrument) and the field or item involved.
#[derive(Debug, thiserror::Error)]
pub enum QuestionnaireError {
    /// The instrument file or folder cannot be read at all.
    #[error("cannot read questionnaire {}", path.display())]
    Read {
        /// The file or folder that was read.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// The file is not valid JSON, or a field is missing or has the wrong type.
    #[error(
        "{source_name}: {message}; fix the file (see crates/tamer-questionnaires/src/lib.rs for the format)"
    )]
    Parse {
        /// The file (or name the caller gave the text).
        source_name: String,
        /// The JSON parser's message, with the field path in front where known.
        message: String,
    },
    /// The file parses but a field's value makes no sense (an unknown item id, a bad range, ...).
    #[error("{source_name}: field `{field}`: {message}")]
    Invalid {
        /// The file (or name the caller gave the text).
        source_name: String,
        /// Where in the file, e.g. `items[3].scale` or `scoring.subscales[0].reverse`.
        field: String,
        /// What is wrong and, where obvious, how to fix it.
        message: String,
    },
    /// Two files in one folder declare the same instrument id.
    #[error(
        "instrument id `{id}` is declared by both {first} and {second}; give each file its own id"
    )]
    DuplicateId {
        /// The repeated id.
        id: String,
        /// The first file declaring it.
        first: String,
        /// The second file declaring it.
        second: String,
    },
    /// A filled-in form is incomplete or has values its scales do not allow.
    #[error(
        "{instrument}: the form cannot be submitted: {}",
        ProblemList(problems)
    )]
    Answers {
        /// The instrument's id.
        instrument: String,
        /// Every problem found, one per item, in the instrument's item order.
        problems: Vec<AnswerProblem>,
    },
}

/// Shorthand for this crate's results.
pub type Result<T> = std::result::Result<T, QuestionnaireError>;

/// One item's problem in a filled-in form, for the GUI to show next to that item.
#[derive(Debug, Clone, PartialEq)]
pub struct AnswerProblem {
    /// The item's id (or the unknown id found in the answers).
    pub item: String,
    /// What is wrong.
    pub kind: ProblemKind,
}

/// What is wrong with one item's answer.
#[derive(Debug, Clone, PartialEq)]
pub enum ProblemKind {
    /// The item has no answer.
    Missing,
    /// The answers name an item the instrument does not have (a typo or another form's answer).
    UnknownItem,
    /// The answer is of the wrong kind or outside what the item's scale allows.
    NotAllowed(String),
}

impl fmt::Display for AnswerProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.kind {
            ProblemKind::Missing => write!(f, "item `{}` is not answered", self.item),
            ProblemKind::UnknownItem => write!(f, "`{}` is not an item of this form", self.item),
            ProblemKind::NotAllowed(why) => write!(f, "item `{}`: {why}", self.item),
        }
    }
}

struct ProblemList<'a>(&'a [AnswerProblem]);

impl fmt::Display for ProblemList<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, p) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str("; ")?;
            }
            write!(f, "{p}")?;
        }
        Ok(())
    }
}
