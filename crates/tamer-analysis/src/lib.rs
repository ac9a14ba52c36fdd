//! The study's statistics: linear mixed models with one random intercept per
//! participant, Type III F and t tests with Satterthwaite's df that agree with R's
//! lmerTest, pairwise contrasts (Holm or Tukey), and the report with its figures.
//!
//! # The pieces
//! - [`Table`] reads a tidy CSV; [`ModelSpec`] names response, fixed effects (main
//!   effects, treatment coding) and the grouping factor; [`Design`] builds `X`, `y` and
//!   the groups and names any column or term at fault.
//! - [`LmmFit::fit`] fits by REML or ML (the method is in the `lmm` module docs);
//!   [`LmmFit::anova`], [`LmmFit::coefficients`], [`LmmFit::pairwise`],
//!   [`LmmFit::contest_1d`] and [`LmmFit::contest_md`] test it.
//! - [`ModelSummary`] is all of that as plain data (what `tamer-lab analyze --csv
//!   --json` prints); [`write_report`] writes the whole study report.
//!
//! Denominator df are Satterthwaite's (lmerTest's default) or, on request
//! ([`LmmFit::use_kenward_roger`]), Kenward-Roger's as pbkrtest computes them.
//!
//! # The study export (input of [`write_report`])
//! `DATA_DIR/outcomes.csv`, one row per participant and condition. Needed columns:
//!
//! | column | type | meaning |
//! |---|---|---|
//! | `participant` | text | participant id (the random intercept's group) |
//! | `domain` | text | `mountain_car` or `reach`; each domain is analysed on its own |
//! | `condition` | text | the Deep TAMER variant (always a factor) |
//! | `sus` | number | System Usability Scale score, 0-100 |
//! | `tlx_raw` | number | raw (unweighted) NASA-TLX workload |
//! | `agent_score` | number | the trained agent's mean return |
//! | covariates | number or text | by default `nars_total`, `age`, `gender`, `education` (per participant); text columns are factors |
//!
//! The export's other columns (`condition_position`, `tlx_weighted`, `nars_s1..3`, ...)
//! are ignored unless chosen as covariates. Empty cells and `NA` are missing values; rows
//! missing a value a model uses are dropped from that model (and the report says so).
//!
//! `DATA_DIR/feedback.csv` (optional), one row per feedback event. Needed columns:
//! `participant`, `condition`, `source` (`key` or `speech`), `value` (number; its sign is
//! the feedback's), `oracle_value` (number; the simulated oracle's verdict on that step,
//! sign compared with `value`; empty when the oracle had none). `time`, `step` and
//! `transcript` are in the export but not needed here.
mod design;
mod error;
mod feedback;
mod inference;
mod kenward_roger;
mod lmm;
pub mod plots;
mod ptukey;
mod report;
mod summary;
mod table;
mod varpar;

pub use design::{Design, ModelSpec, Term, TermKind};
pub use error::{AnalysisError, Result};
pub use feedback::{FEEDBACK_COLUMNS, FeedbackQuality, feedback_quality};
pub use inference::{
    Adjust, AnovaRow, Coefficient, FTest, PairwiseContrast, TTest, combine_ddf, holm,
};
pub use lmm::{Ddf, LmmFit, Method};
pub use ptukey::{ptukey, ptukey_upper};
pub use report::{
    Covariates, DEFAULT_COVARIATES, OUTCOME_COLUMNS, OUTCOMES, OutcomeReport, ReportOptions,
    StudyReport, write_report,
};
pub use summary::{Block, ModelSummary, p_text, to_html, to_markdown};
pub use table::{Table, is_missing};
