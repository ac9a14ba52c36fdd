//! The study's statistics: linear mixed models with one random intercept per
//! participant, Type III F and t tests with Satterthwaite's df that agree with R's
//! lmerTest, effect sizes (partial eta squared, Nakagawa's R squared), pairwise contrasts
//! (Holm or Tukey), and the report with its figures.
//!
//! # The pieces
//! - [`Table`] reads a tidy CSV; [`ModelSpec`] names response, fixed effects (main
//!   effects and their interactions, `a:b`, treatment coding) and the grouping factor;
//!   [`Design`] builds `X`, `y` and the groups and names any column or term at fault.
//! - [`LmmFit::fit`] fits by REML or ML (the method is in the `lmm` module docs);
//!   [`LmmFit::anova`] (Type III F tests with lmerTest's Sum Sq and Mean Sq and
//!   [`eta_squared_partial`]), [`LmmFit::r_squared`], [`LmmFit::coefficients`],
//!   [`LmmFit::pairwise`], [`LmmFit::contest_1d`] and [`LmmFit::contest_md`] test it.
//! - [`ModelSummary`] is all of that as plain data (what `tamer-lab analyze --csv
//!   --json` prints), with a sentence saying what the contrasts are and over which
//!   family they are adjusted; [`write_report`] writes the whole study report.
//!
//! Denominator df are Satterthwaite's (lmerTest's default) or, on request
//! ([`LmmFit::use_kenward_roger`]), Kenward-Roger's as pbkrtest computes them.
//!
//! # The study report ([`write_report`])
//! Per domain, and in each in the paper's Fig. 2 order (usability, workload, agent
//! score): `outcome ~ condition + covariates + (1 | participant)` with its ANOVA table,
//! R squared, coefficients, variance components, pairwise contrasts, a Fig. 2-style plot
//! and a Q-Q plot; then the domain's learning curves from `episodes.csv`. With two or
//! more domains, also `outcome ~ domain * condition + covariates + (1 | participant)`
//! over all of them, with the `domain:condition` F test. Then the feedback-quality table.
//! Markdown, HTML and JSON ([`StudyReport`]), figures as PNG and SVG.
//!
//! # The study export (input of [`write_report`])
//! `DATA_DIR/outcomes.csv`, one row per participant and condition. Needed columns:
//!
//! | column | type | meaning |
//! |---|---|---|
//! | `participant` | text | participant id (the random intercept's group) |
//! | `domain` | text | `mountain_car` or `reach`; each domain is analysed on its own, and two or more together with `domain * condition` |
//! | `condition` | text | the Deep TAMER variant (always a factor) |
//! | `sus` | number | System Usability Scale score, 0-100 |
//! | `tlx_raw` | number | raw (unweighted) NASA-TLX workload |
//! | `agent_score` | number | the trained agent's mean return |
//! | covariates | number or text | by default [`DEFAULT_COVARIATES`]: `nars_total`, `age`, `race` (text: `asian`, `black`, `white`, `prefer_not_to_say`, ...), `gender`, `education` (per participant); text columns are factors; a default the export has no values for is left out and named in the report |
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
//!
//! `DATA_DIR/episodes.csv` (optional), one row per training episode. Needed columns
//! ([`EPISODE_COLUMNS`]): `participant`, `domain`, `condition`, `episode` (number),
//! `episode_return` (number; empty or `NA` rows are left out). `condition_position`,
//! `steps` and `training_seconds` are in the export but not needed here.
mod curves;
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
mod type3;
mod varpar;

pub use curves::{CurvePoint, EPISODE_COLUMNS, LearningCurve, learning_curves};
pub use design::{Design, ModelSpec, Term, TermKind};
pub use error::{AnalysisError, Result};
pub use feedback::{FEEDBACK_COLUMNS, FeedbackQuality, feedback_quality};
pub use inference::{
    Adjust, AnovaRow, Coefficient, FTest, PairwiseContrast, TTest, combine_ddf,
    eta_squared_partial, holm,
};
pub use lmm::{Ddf, LmmFit, Method, RSquared};
pub use ptukey::{ptukey, ptukey_upper};
pub use report::{
    Covariates, DEFAULT_COVARIATES, DomainCurves, OUTCOME_COLUMNS, OUTCOMES, OutcomeReport,
    ReportOptions, StudyReport, write_report,
};
pub use summary::{Block, ModelSummary, p_text, to_html, to_markdown};
pub use table::{Table, is_missing};
