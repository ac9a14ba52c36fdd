//! The study report: from a study export directory to Markdown, HTML, JSON and figures.
//!
//! For each domain and each outcome, in the order of the paper's Fig. 2 (usability, then
//! workload, then agent score), it fits `outcome ~ condition + covariates + (1 |
//! participant)` by REML, as the paper's Section V does, and shows the Type III F table
//! (with sums of squares and partial eta squared), Nakagawa's marginal and conditional
//! R squared, the coefficients, the variance components, the pairwise comparisons of the
//! conditions (their method and family stated), a Q-Q plot of the residuals and a Fig.
//! 2-style plot; then, from `episodes.csv` when the export has it, the domain's learning
//! curves.
//!
//! The paper analysed each domain on its own (only mountain car, as no Fetch-Reach
//! participant succeeded); the report does the same, one section per domain (or only
//! the domains asked for). When two or more domains are analysed it also fits the 2 x 4
//! design as one model, `outcome ~ domain * condition + covariates + (1 | participant)`,
//! and reports its F tests with the `domain:condition` interaction. Then the
//! feedback-quality table. A model that cannot be fitted (e.g. a covariate with one level
//! in a small domain) is shown with its error in place of its tables.
use std::path::{Path, PathBuf};

use crate::curves::{LearningCurve, learning_curves};
use crate::design::{Design, ModelSpec, TermKind};
use crate::error::{AnalysisError, Result};
use crate::feedback::{FeedbackQuality, feedback_quality};
use crate::inference::Adjust;
use crate::lmm::{LmmFit, Method};
use crate::plots::{ConditionPoints, Significance, condition_plot, learning_curve_plot, qq_plot};
use crate::summary::{Block, ModelSummary, p_text, to_html, to_markdown};
use crate::table::{Table, is_missing};

/// The outcomes analysed, in the order the report shows them (the paper's Fig. 2:
/// usability, workload, agent score): column of `outcomes.csv` and the name shown.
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

/// The paper's covariates: baseline trust (NARS total), age, race, gender, education
/// (`race` and the other text columns are factors).
pub const DEFAULT_COVARIATES: [&str; 5] = ["nars_total", "age", "race", "gender", "education"];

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

/// One outcome in one domain (or in the model of all domains): the fit's summary or why
/// there is none.
#[derive(Clone, Debug, serde::Serialize)]
pub struct OutcomeReport {
    /// The domain (e.g. `mountain_car`); for the model of several domains their names
    /// joined by `+` (e.g. `mountain_car+reach`).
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
    /// With two or more domains, one entry per outcome for `outcome ~ domain * condition
    /// + covariates + (1 | participant)` over all of them (empty otherwise).
    pub combined: Vec<OutcomeReport>,
    /// The learning curves per domain (empty when the export has no `episodes.csv`).
    pub learning_curves: Vec<DomainCurves>,
    /// The feedback-quality table (empty when the export has no `feedback.csv`).
    pub feedback: Vec<FeedbackQuality>,
    /// Files written, relative to the report directory.
    pub files: Vec<String>,
}

/// One domain's learning curves from `episodes.csv` and their figure.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DomainCurves {
    /// The domain.
    pub domain: String,
    /// One curve per condition.
    pub curves: Vec<LearningCurve>,
    /// Figure files written (PNG and SVG), relative to the report directory.
    pub figures: Vec<String>,
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> AnalysisError + '_ {
    move |source| AnalysisError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Reads `data_dir/outcomes.csv` (and `feedback.csv` and `episodes.csv` if present) and
/// writes `report.md`, `report.html`, `report.json` and the figures into `out_dir`.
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
    let episodes_path = data_dir.join("episodes.csv");
    let episodes = if episodes_path.is_file() {
        Some(Table::read_csv(&episodes_path)?)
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
             intercept per participant ({}), one model per outcome and domain; F tests are \
             Type III with Satterthwaite's df, with lmerTest's sums of squares and partial \
             eta squared; R squared is Nakagawa & Schielzeth's; pairwise p-values are {} \
             within each outcome and domain. Outcomes are shown in the order of the paper's \
             Fig. 2: usability, workload, agent score. Figures show each participant's value \
             (grey), the condition mean (black bar) with its 95% t confidence interval, and \
             brackets for adjusted p < 0.05 (*) and p < 0.01 (**).",
            data_dir.display(),
            match options.method {
                Method::Reml => "REML",
                Method::Ml => "ML",
            },
            match options.adjust {
                Adjust::Holm => "Holm-adjusted",
                Adjust::Tukey => "Tukey-adjusted",
                Adjust::None => "not adjusted",
            }
        )),
        Block::Paragraph(covariates_sentence(&covariates, &covariates_left_out)),
    ];
    if episodes.is_none() {
        blocks.push(Block::Paragraph(
            "**The export has no `episodes.csv`**, so there are no learning curves.".into(),
        ));
    }
    let condition_fixed: Vec<String> = std::iter::once("condition".to_owned())
        .chain(covariates.iter().cloned())
        .collect();
    let mut reports = Vec::new();
    let mut curves = Vec::new();
    let mut files = Vec::new();
    for domain in &domains {
        blocks.push(Block::Heading(2, format!("Domain: {domain}")));
        let table = outcomes.filter_eq(domain_col, domain);
        let model = Model {
            table: &table,
            domain,
            file_label: domain,
            fixed: &condition_fixed,
            scope: "this outcome and domain",
            condition_figure: true,
        };
        for (outcome, label) in OUTCOMES {
            blocks.push(Block::Heading(3, format!("{label} — {domain}")));
            let report = analyse_outcome(&model, (outcome, label), options, out_dir, &mut blocks);
            files.extend(report.figures.iter().cloned());
            reports.push(report);
        }
        if let Some(episodes) = &episodes {
            blocks.push(Block::Heading(3, format!("Learning curves — {domain}")));
            let order = condition_order(&table, options)?;
            let domain_curves = learning_curves(episodes, domain, &order)?;
            if domain_curves.is_empty() {
                blocks.push(Block::Paragraph(format!(
                    "`episodes.csv` has no episode with a return for {domain}."
                )));
                continue;
            }
            let plotted: Vec<_> = domain_curves.iter().map(|c| c.reached_by_most()).collect();
            let (png, svg) = learning_curve_plot(
                &out_dir.join(format!("learning_curve_{domain}")),
                &format!("Learning curves, {domain}"),
                &plotted,
            )?;
            let names = [file_name(&png), file_name(&svg)];
            blocks.push(Block::Figure {
                png: names[0].clone(),
                svg: names[1].clone(),
                caption: format!(
                    "Mean episode return per training episode and condition ({domain}), with \
                     the 95% t confidence interval over participants; each curve ends at the \
                     last episode that at least half of its participants reached"
                ),
            });
            files.extend(names.iter().cloned());
            curves.push(DomainCurves {
                domain: domain.clone(),
                curves: domain_curves,
                figures: names.to_vec(),
            });
        }
    }

    let mut combined = Vec::new();
    if domains.len() >= 2 {
        let label = domains.join("+");
        blocks.push(Block::Heading(
            2,
            format!("All domains: domain × condition ({})", domains.join(", ")),
        ));
        blocks.push(Block::Paragraph(format!(
            "The {}-domain x {}-condition design as one model per outcome, `outcome ~ domain * \
             condition{} + (1 | participant)` (domain between participants, condition within), \
             fitted to the rows of {}. Its Type III tests are lmerTest's: `domain` and \
             `condition` are tested averaged equally over the other's levels, and \
             `domain:condition` asks whether the conditions differ differently in the domains.",
            domains.len(),
            condition_levels(&outcomes, &domains, domain_col)?,
            covariates
                .iter()
                .map(|c| format!(" + {c}"))
                .collect::<String>(),
            domains.join(" and ")
        )));
        let table = Table {
            rows: outcomes
                .rows
                .iter()
                .filter(|r| domains.contains(&r[domain_col]))
                .cloned()
                .collect(),
            ..outcomes.clone()
        };
        let fixed: Vec<String> = ["domain", "condition"]
            .into_iter()
            .map(str::to_owned)
            .chain(covariates.iter().cloned())
            .chain(std::iter::once("domain:condition".to_owned()))
            .collect();
        let model = Model {
            table: &table,
            domain: &label,
            file_label: "all_domains",
            fixed: &fixed,
            scope: "this outcome over all domains",
            condition_figure: false,
        };
        for (outcome, name) in OUTCOMES {
            blocks.push(Block::Heading(3, format!("{name} — all domains")));
            let report = analyse_outcome(&model, (outcome, name), options, out_dir, &mut blocks);
            files.extend(report.figures.iter().cloned());
            combined.push(report);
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
        combined,
        learning_curves: curves,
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

/// One kind of model of the report: the rows it is fitted to and its fixed effects.
struct Model<'a> {
    /// The rows (one domain's, or all analysed domains').
    table: &'a Table,
    /// The domain as the report names it.
    domain: &'a str,
    /// The domain as it appears in figure file names.
    file_label: &'a str,
    /// Fixed effects, `condition` among them.
    fixed: &'a [String],
    /// The family of the pairwise contrasts, in words.
    scope: &'a str,
    /// Whether to draw the Fig. 2-style condition plot (the Q-Q plot is always drawn).
    condition_figure: bool,
}

/// The conditions in the models' level order: sorted, the reference first.
fn condition_order(table: &Table, options: &ReportOptions) -> Result<Vec<String>> {
    let condition = table.column_index("condition", "")?;
    let mut levels: Vec<String> = table.rows.iter().map(|r| r[condition].clone()).collect();
    levels.sort();
    levels.dedup();
    if let Some(at) = options
        .reference
        .as_ref()
        .and_then(|reference| levels.iter().position(|l| l == reference))
    {
        let level = levels.remove(at);
        levels.insert(0, level);
    }
    Ok(levels)
}

/// How many conditions the rows of `domains` hold.
fn condition_levels(outcomes: &Table, domains: &[String], domain_col: usize) -> Result<usize> {
    let condition = outcomes.column_index("condition", "")?;
    let mut levels: Vec<&String> = outcomes
        .rows
        .iter()
        .filter(|r| domains.contains(&r[domain_col]))
        .map(|r| &r[condition])
        .collect();
    levels.sort();
    levels.dedup();
    Ok(levels.len())
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Fits one outcome (its column and the name shown), appends its blocks, draws its figures.
fn analyse_outcome(
    model: &Model,
    (outcome, label): (&str, &str),
    options: &ReportOptions,
    out_dir: &Path,
    blocks: &mut Vec<Block>,
) -> OutcomeReport {
    let factors: Vec<String> = ["condition", "domain"]
        .into_iter()
        .filter(|f| model.fixed.iter().any(|c| c == f))
        .map(str::to_owned)
        .collect();
    let spec = ModelSpec {
        response: outcome.to_owned(),
        fixed: model.fixed.to_vec(),
        group: "participant".to_owned(),
        factors,
        references: options
            .reference
            .iter()
            .map(|r| ("condition".to_owned(), r.clone()))
            .collect(),
    };
    let mut report = OutcomeReport {
        domain: model.domain.to_owned(),
        outcome: outcome.to_owned(),
        model: None,
        error: None,
        figures: Vec::new(),
    };
    let fitted = Design::build(model.table, &spec)
        .and_then(|design| LmmFit::fit(design, options.method))
        .and_then(|fit| {
            let summary =
                ModelSummary::new_in_scope(&fit, Some("condition"), options.adjust, model.scope);
            let figures = draw_figures(model, &fit, &summary, outcome, label, out_dir)?;
            Ok((summary, figures))
        });
    match fitted {
        Ok((summary, figures)) => {
            blocks.extend(summary.blocks());
            let mut tests = Vec::new();
            for (term, name) in [
                ("condition", "Condition"),
                ("domain:condition", "Domain x condition"),
            ] {
                if let Some(row) = summary.anova.iter().find(|r| r.term == term) {
                    tests.push(format!(
                        "{name}: F({}, {:.0}) = {:.3}, p = {}, partial eta^2 = {:.3}.",
                        row.test.num_df,
                        row.test.den_df,
                        row.test.f,
                        p_text(row.test.p),
                        row.eta2_partial
                    ));
                }
            }
            if !tests.is_empty() {
                blocks.push(Block::Paragraph(tests.join(" ")));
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

/// The Fig. 2-style plot (when the model asks for it) and the Q-Q plot of one fit;
/// `(png, svg, caption)` each.
fn draw_figures(
    model: &Model,
    fit: &LmmFit,
    summary: &ModelSummary,
    outcome: &str,
    label: &str,
    out_dir: &Path,
) -> Result<Vec<(String, String, String)>> {
    let (table, domain) = (model.table, model.domain);
    let stem =
        |kind: &str| -> PathBuf { out_dir.join(format!("{kind}_{}_{outcome}", model.file_label)) };
    let mut out = Vec::new();
    if model.condition_figure {
        out.push(condition_figure(
            table,
            fit,
            summary,
            domain,
            outcome,
            label,
            &stem("conditions"),
        )?);
    }
    let (png, svg) = qq_plot(
        &stem("qq"),
        &format!("Q-Q plot of residuals: {outcome}, {domain}"),
        fit.residuals.as_slice(),
        fit.sigma,
    )?;
    out.push((
        file_name(&png),
        file_name(&svg),
        format!("Normal Q-Q plot of the conditional residuals ({label}, {domain})"),
    ));
    Ok(out)
}

/// The Fig. 2-style plot of one fit's conditions.
fn condition_figure(
    table: &Table,
    fit: &LmmFit,
    summary: &ModelSummary,
    domain: &str,
    outcome: &str,
    label: &str,
    stem: &Path,
) -> Result<(String, String, String)> {
    let design = &fit.design;
    let condition = table.column_index("condition", "")?;
    let response = table.column_index(outcome, "")?;
    let levels = design
        .terms
        .iter()
        .find(|t| t.name == "condition")
        .and_then(|t| match &t.kind {
            TermKind::Factor { levels } => Some(levels.clone()),
            _ => None,
        })
        .unwrap_or_default();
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
    let (png, svg) = condition_plot(
        stem,
        &format!("{label}, {domain}"),
        label,
        &points,
        &significant,
    )?;
    Ok((
        file_name(&png),
        file_name(&svg),
        format!("{label} per condition ({domain}): means with 95% CI and each participant"),
    ))
}
