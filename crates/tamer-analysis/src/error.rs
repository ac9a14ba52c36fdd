//! What can go wrong between a CSV file and a fitted model, each naming the file,
//! column or term at fault and, where there is one, the fix.
use std::path::PathBuf;

/// Errors of reading data, building a design and fitting a model.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// The file could not be opened or read.
    #[error("cannot read {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// The CSV parser rejected the file (ragged rows, bad quoting, ...).
    #[error("{path} is not a valid CSV file")]
    Csv {
        /// The file.
        path: PathBuf,
        /// The parser's reason.
        source: csv::Error,
    },
    /// A column the analysis needs is not in the header.
    #[error("{source_name} has no column `{column}` (its columns: {available}); {hint}")]
    MissingColumn {
        /// The file (or table) read.
        source_name: String,
        /// The column that is needed.
        column: String,
        /// The columns the file has, comma separated.
        available: String,
        /// What to do about it.
        hint: String,
    },
    /// A value in a column used as a number does not parse as one.
    #[error(
        "{source_name}, line {line}: column `{column}` holds `{value}`, which is not a number; \
         fix the value, or, if `{column}` is categorical, declare it a factor (--factor {column})"
    )]
    NotNumeric {
        /// The file (or table) read.
        source_name: String,
        /// The 1-based line number in the file (the header is line 1).
        line: usize,
        /// The column.
        column: String,
        /// The offending text.
        value: String,
    },
    /// A column the model uses has no value in any row, so every row would be dropped.
    #[error(
        "{source_name}: column `{column}` is empty (blank or NA) in all {rows} rows, so no row \
         can be used; {hint}"
    )]
    EmptyColumn {
        /// The file (or table) read.
        source_name: String,
        /// The empty column.
        column: String,
        /// Rows in the table.
        rows: usize,
        /// What to do about it.
        hint: String,
    },
    /// A factor that has only one level after dropping incomplete rows.
    #[error(
        "factor `{column}` has a single level (`{level}`) in the {rows} rows used, so it has no \
         effect to estimate; drop it from the fixed effects"
    )]
    SingleLevel {
        /// The factor.
        column: String,
        /// Its only level.
        level: String,
        /// Rows used in the fit.
        rows: usize,
    },
    /// The reference level asked for is not a level of the factor.
    #[error("`{level}` is not a level of `{column}` (its levels: {levels})")]
    UnknownLevel {
        /// The factor.
        column: String,
        /// The level asked for.
        level: String,
        /// Its levels, comma separated.
        levels: String,
    },
    /// The fixed-effects design matrix is not of full column rank.
    #[error(
        "the fixed-effects design is singular: term `{term}` is {detail}; remove `{term}` or a \
         term it is confounded with"
    )]
    SingularDesign {
        /// The first term (in model order) whose columns add no new information.
        term: String,
        /// Why, in words.
        detail: String,
    },
    /// The model leaves no residual variance (identical answers, say), so nothing can be tested.
    #[error(
        "the model fits `{response}` exactly (residual variance 0): {why}; F tests and contrasts \
         need variation between the observations"
    )]
    ExactFit {
        /// The response.
        response: String,
        /// Which exact fit it is, in words.
        why: String,
    },
    /// Not enough data for the model asked for.
    #[error("{0}")]
    TooFewObservations(String),
    /// A term was named twice or also used as response or grouping factor.
    #[error("invalid model: {0}")]
    InvalidModel(String),
    /// Writing a figure failed.
    #[error("cannot draw {path}: {message}")]
    Plot {
        /// The figure's file.
        path: PathBuf,
        /// The plotting backend's reason.
        message: String,
    },
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, AnalysisError>;
