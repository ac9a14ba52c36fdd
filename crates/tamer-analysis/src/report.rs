//! The study report: from a study export directory to Markdown, HTML, JSON and figures.
//!
//! For each domain and each outcome (SUS, raw TLX, agent score) it fits
//! `outcome ~ condition + covariates + (1 | participant)` by REML, as the paper's
//! Section V does, and shows the Type III F table, the coefficients, the variance
//! components, the pairwise comparisons of the conditions, a Q-Q plot of the
//! residuals and a Fig. 2-style plot; then the feedback-quality table.
//!
//! The paper analysed each domain on its own (only mountain car, as no Fetch-Reach
//! participant succeeded); the report does the same, one section per domain (or only
//! the domains asked for). A model that cannot be fitted (e.g. a covariate with one
//! level in a small domain) is shown with its error in place of its tables.
use std::path::{Path, PathBuf};

use crate::design::{Design, ModelSpec};
use crate::error::{AnalysisError, Result};
use crate::feedback::{FeedbackQuality, feedback_quality};
use crate::inference::Adjust;
use crate::lmm::{LmmFit, Method};
use crate::plots::{ConditionPoints, Significance, condition_plot, qq_plot};
use crate::summary::{Block, ModelSummary, p_text, to_html, to_markdown};
use crate::table::{Table, is_missing};

/// The outcomes analysed: column of `outcomes.csv` and the name shown.
pub const OUTCOMES: [(&str, &str); 3] = [
    ("sus", "Usability (SUS)"),
    ("tlx_raw", "Workload (raw NASA-TLX)"),
    ("agent_score", "Agent score"),
];

/// Columns of `outcomes.csv` the report always needs (covariates come on top).
pub const OUTCOME_COLUMNS: [&str; 6] = [
    "participant",
    "domain",
    "condition",
    "sus",
    "tlx_raw",
    "agent_score",
];

/// The paper's covariates: baseline trust (NARS total), age, gender, education. (The
/// paper also lists race, which the study export does not record.)
pub const DEFAULT_COVARIATES: [&str; 4] = ["nars_total", "age", "gender", "education"];

/// Which covariates enter every model beside `condition`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Covariates {
    /// The paper's [`DEFAULT_COVARIATES`] that the export holds values for; the others are
    /// named in the report as left out (a study without a NARS survey still gets a report).
    PaperDefaults,
    /// Exactly these columns of `outcomes.csv`; a missing one is an error.
    Chosen(Vec<String>),
}

/// What to analyse and how.
#[derive(Clone, Debug)]
pub struct ReportOptions {
    /// Fixed-effect covariates beside `condition` (columns of `outcomes.csv`).
    pub covariates: Covariates,
    /// The reference condition (default: the first in sorted order, as R).
    pub reference: Option<String>,
    /// Adjustment of the pairwise p-values.
    pub adjust: Adjust,
    /// REML (default) or ML.
    pub method: Method,
    /// Domains to analyse; empty means every domain in the export.
    pub domains: Vec<String>,
}

impl Default for ReportOptions {
    fn default() -> Self {
        Self {
            covariates: Covariates::PaperDefaults,
            reference: None,
            adjust: Adjust::Holm,
            method: Method::Reml,
            domains: Vec::new(),
        }
    }
}

/// One outcome in one domain: the fit's summary or why there is none.
#[derive(Clone, Debug, serde::Serialize)]
pub struct OutcomeReport {
    /// The domain (e.g. `mountain_car`).
    pub domain: String,
    /// The outcome column.
    pub outcome: String,
    /// The model's results, if it could be fitted.
    pub model: Option<ModelSummary>,
    /// The error that prevented the fit.
    pub error: Option<String>,
    /// Figure files written (PNG and SVG), relative to the report directory.
    pub figures: Vec<String>,
}

/// What `write_report` produced.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StudyReport {
    /// The covariates every model used.
    pub covariates: Vec<String>,
    /// Paper-default covariates left out because the export has no values for them.
    pub covariates_left_out: Vec<String>,
    /// One entry per domain and outcome.
    pub outcomes: Vec<OutcomeReport>,
    /// The feedback-quality table (empty when the export has no `feedback.csv`).
    pub feedback: Vec<FeedbackQuality>,
    /// Files written, relative to the report directory.
    pub files: Vec<String>,
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> AnalysisError + '_ {
    move |source| AnalysisError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Reads `data_dir/outcomes.csv` (and `feedback.csv` if present) and writes
/// `report.md`, `report.html`, `report.json` and the figures into `out_dir`.
pub fn write_report(
    data_dir: &Path,
    out_dir: &Path,
    options: &ReportOptions,
) -> Result<StudyReport> {
    let outcomes_path = data_dir.join("outcomes.csv");
    if !outcomes_path.is_file() {
        return Err(AnalysisError::Io {
            path: outcomes_path,
            source: std::io::Error::new(
                std::io::ErrorKind::NotFound,
                "no outcomes.csv here; pass the directory a study run exported",
            ),
        });
    }
    let outcomes = Table::read_csv(&outcomes_path)?;
    let hint = "outcomes.csv must have one row per participant and condition with the study \
                export's columns (see the tamer-analysis crate docs)";
    for column in OUTCOME_COLUMNS {
        outcomes.column_index(column, hint)?;
    }
    let (covariates, covariates_left_out) = match &options.covariates {
        Covariates::Chosen(columns) => {
            for column in columns {
                outcomes.column_index(
                    column,
                    "choose covariates that the export has with --covariates (comma separated, \
                     or empty for none)",
                )?;
            }
            (columns.clone(), Vec::new())
        }
        Covariates::PaperDefaults => DEFAULT_COVARIATES
            .iter()
            .map(|c| (*c).to_owned())
            .partition(|c| {
                outcomes
                    .columns
                    .iter()
                    .position(|h| h == c)
                    .is_some_and(|i| outcomes.rows.iter().any(|row| !is_missing(&row[i])))
            }),
    };
    let feedback_path = data_dir.join("feedback.csv");
    let feedback = if feedback_path.is_file() {
        Some(feedback_quality(&Table::read_csv(&feedback_path)?)?)
    } else {
        None
    };
    std::fs::create_dir_all(out_dir).map_err(io_error(out_dir))?;

    let domain_col = outcomes.column_index("domain", hint)?;
    let mut domains: Vec<String> = outcomes
        .rows
        .iter()
        .map(|r| r[domain_col].clone())
        .collect();
    domains.sort();
    domains.dedup();
    for wanted in &options.domains {
        if !domains.contains(wanted) {
            return Err(AnalysisError::UnknownLevel {
                column: "domain".into(),
                level: wanted.clone(),
                levels: domains.join(", "),
            });
        }
    }
    if !options.domains.is_empty() {
        domains.retain(|d| options.domains.contains(d));
    }

    let mut blocks = vec![
        Block::Heading(1, "Study report".into()),
        Block::Paragraph(format!(
            "Data: `{}`. Each outcome is fitted with a linear mixed model with a random \
             intercept per participant ({}); F tests are Type III with Satterthwaite's df, \
             pairwise p-values are {}-adjusted. Figures show each participant's value (grey), \
             the condition mean (black bar) with its 95% t confidence interval, and brackets \
             for adjusted p < 0.05 (*) and p < 0.01 (**).",
            data_dir.display(),
            match options.method {
                Method::Reml => "REML",
                Method::Ml => "ML",
            },
            match options.adjust {
                Adjust::Holm => "Holm",
                Adjust::Tukey => "Tukey",
                Adjust::None => "not",
            }
        )),
        Block::Paragraph(covariates_sentence(&covariates, &covariates_left_out)),
    ];
    let mut reports = Vec::new();
    let mut files = Vec::new();
    for domain in &domains {
        blocks.push(Block::Heading(2, format!("Domain: {domain}")));
        let table = outcomes.filter_eq(domain_col, domain);
        for (outcome, label) in OUTCOMES {
            blocks.push(Block::Heading(3, format!("{label} — {domain}")));
            let report = analyse_outcome(
                &table,
                domain,
                (outcome, label),
                &covariates,
                options,
                out_dir,
                &mut blocks,
            );
            files.extend(report.figures.iter().cloned());
            reports.push(report);
        }
    }

    blocks.push(Block::Heading(2, "Feedback quality".into()));
    match &feedback {
        None => blocks.push(Block::Paragraph(
            "**The export has no `feedback.csv`**, so there is no feedback-quality table.".into(),
        )),
        Some(rows) => {
            blocks.push(Block::Paragraph(
                "Share of feedback whose sign disagrees with the environment's oracle, per \
                 participant and condition (Section VI a of the paper). An event is judged when \
                 both the feedback value and the oracle's verdict are non-zero."
                    .into(),
            ));
            blocks.push(Block::Table {
                header: [
                    "participant",
                    "condition",
                    "events",
                    "speech",
                    "judged",
                    "disagreeing",
                    "share",
                ]
                .map(str::to_owned)
                .to_vec(),
                rows: rows
                    .iter()
                    .map(|q| {
                        vec![
                            q.participant.clone(),
                            q.condition.clone(),
                            q.events.to_string(),
                            q.speech_events.to_string(),
                            q.judged.to_string(),
                            q.disagreeing.to_string(),
                            if q.share_disagreeing.is_nan() {
                                "NA".into()
                            } else {
                                format!("{:.3}", q.share_disagreeing)
                            },
                        ]
                    })
                    .collect(),
            });
        }
    }

    let report = StudyReport {
        covariates,
        covariates_left_out,
        outcomes: reports,
        feedback: feedback.unwrap_or_default(),
        files: {
            files.extend(["report.md", "report.html", "report.json"].map(str::to_owned));
            files
        },
    };
    let write = |name: &str, text: String| {
        let path = out_dir.join(name);
        std::fs::write(&path, text).map_err(io_error(&path))
    };
    write("report.md", to_markdown(&blocks))?;
    write("report.html", to_html("Study report", &blocks))?;
    write(
        "report.json",
        serde_json::to_string_pretty(&report).expect("report is plain data"),
    )?;
    Ok(report)
}

/// The report's sentence on which covariates the models adjust for.
fn covariates_sentence(used: &[String], left_out: &[String]) -> String {
    let quoted = |columns: &[String]| {
        columns
            .iter()
            .map(|c| format!("`{c}`"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut sentence = if used.is_empty() {
        "Covariates: none (condition is the only fixed effect).".to_owned()
    } else {
        format!("Covariates beside condition: {}.", quoted(used))
    };
    if !left_out.is_empty() {
        sentence.push_str(&format!(
            " Left out because the export has no values for them: {} (the study did not \
             collect them).",
            quoted(left_out)
        ));
    }
    sentence
}

/// Fits one outcome (its column and the name shown), appends its blocks, draws its figures.
fn analyse_outcome(
    table: &Table,
    domain: &str,
    (outcome, label): (&str, &str),
    covariates: &[String],
    options: &ReportOptions,
    out_dir: &Path,
    blocks: &mut Vec<Block>,
) -> OutcomeReport {
    let spec = ModelSpec {
        response: outcome.to_owned(),
        fixed: std::iter::once("condition".to_owned())
            .chain(covariates.iter().cloned())
            .collect(),
        group: "participant".to_owned(),
        factors: vec!["condition".to_owned()],
        references: options
            .reference
            .iter()
            .map(|r| ("condition".to_owned(), r.clone()))
            .collect(),
    };
    let mut report = OutcomeReport {
        domain: domain.to_owned(),
        outcome: outcome.to_owned(),
        model: None,
        error: None,
        figures: Vec::new(),
    };
    let fitted = Design::build(table, &spec)
        .and_then(|design| LmmFit::fit(design, options.method))
        .and_then(|fit| {
            let summary = ModelSummary::new(&fit, Some("condition"), options.adjust);
            let figures = draw_figures(table, &fit, &summary, domain, outcome, label, out_dir)?;
            Ok((summary, figures))
        });
    match fitted {
        Ok((summary, figures)) => {
            blocks.extend(summary.blocks());
            if let Some(row) = summary.anova.iter().find(|r| r.term == "condition") {
                blocks.push(Block::Paragraph(format!(
                    "Condition: F({}, {:.0}) = {:.3}, p = {}.",
                    row.test.num_df,
                    row.test.den_df,
                    row.test.f,
                    p_text(row.test.p)
                )));
            }
            for (png, svg, caption) in &figures {
                blocks.push(Block::Figure {
                    png: png.clone(),
                    svg: svg.clone(),
                    caption: caption.clone(),
                });
                report.figures.extend([png.clone(), svg.clone()]);
            }
            report.model = Some(summary);
        }
        Err(error) => {
            blocks.push(Block::Paragraph(format!("**Not fitted:** {error}.")));
            report.error = Some(error.to_string());
        }
    }
    report
}

/// The Fig. 2-style plot and the Q-Q plot of one fit; `(png, svg, caption)` each.
fn draw_figures(
    table: &Table,
    fit: &LmmFit,
    summary: &ModelSummary,
    domain: &str,
    outcome: &str,
    label: &str,
    out_dir: &Path,
) -> Result<Vec<(String, String, String)>> {
    let design = &fit.design;
    let condition = table.column_index("condition", "")?;
    let response = table.column_index(outcome, "")?;
    let levels = match &design.terms[0].kind {
        crate::design::TermKind::Factor { levels } => levels.clone(),
        crate::design::TermKind::Numeric => Vec::new(),
    };
    let points: Vec<ConditionPoints> = levels
        .iter()
        .map(|level| ConditionPoints {
            condition: level.clone(),
            points: design
                .rows_used
                .iter()
                .zip(&design.group)
                .filter(|(r, _)| &table.rows[**r][condition] == level)
                .filter(|(r, _)| !is_missing(&table.rows[**r][response]))
                .map(|(&r, &g)| (g, table.number(r, response).unwrap_or(f64::NAN)))
                .collect(),
        })
        .collect();
    let significant: Vec<Significance> = summary
        .contrasts
        .iter()
        .filter_map(|c| {
            let a = levels.iter().position(|l| *l == c.level_a)?;
            let b = levels.iter().position(|l| *l == c.level_b)?;
            Some(Significance {
                a,
                b,
                p: c.p_adjusted,
            })
        })
        .collect();
    let stem = |kind: &str| -> PathBuf { out_dir.join(format!("{kind}_{domain}_{outcome}")) };
    let name = |p: &Path| {
        p.file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let (png, svg) = condition_plot(
        &stem("conditions"),
        &format!("{label}, {domain}"),
        label,
        &points,
        &significant,
    )?;
    let mut out = vec![(
        name(&png),
        name(&svg),
        format!("{label} per condition ({domain}): means with 95% CI and each participant"),
    )];
    let (png, svg) = qq_plot(
        &stem("qq"),
        &format!("Q-Q plot of residuals: {outcome}, {domain}"),
        fit.residuals.as_slice(),
        fit.sigma,
    )?;
    out.push((
        name(&png),
        name(&svg),
        format!("Normal Q-Q plot of the conditional residuals ({label}, {domain})"),
    ));
    Ok(out)
}
