//! `tamer-lab analyze`: the study report from an export directory, or one mixed model
//! fitted to any tidy CSV.
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use tamer_analysis::{
    Adjust, Covariates, Design, LmmFit, Method, ModelSpec, ModelSummary, ReportOptions, Table,
    to_markdown, write_report,
};

/// Arguments of `tamer-lab analyze`.
#[derive(Debug, Args)]
#[command(
    after_help = "Study report:  tamer-lab analyze --data-dir DATA_DIR --out REPORT_DIR\n\
                  From an export: tamer-lab analyze EXPORT_DIR --out REPORT_DIR\n\
                  Any CSV:       tamer-lab analyze --csv FILE --response COL --fixed condition,age \
                  --random participant [--reference LEVEL] [--json]"
)]
pub struct AnalyzeArgs {
    /// A study export (outcomes.csv, feedback.csv) to write the full report for.
    #[arg(
        value_name = "EXPORT_DIR",
        required_unless_present_any = ["csv", "data_dir"],
        conflicts_with_all = ["csv", "data_dir"]
    )]
    export_dir: Option<PathBuf>,
    /// The session logs themselves (the --data-dir of `study run`): exported into
    /// <out>/export first, then reported on.
    #[arg(long, value_name = "DIR", conflicts_with = "csv")]
    data_dir: Option<PathBuf>,
    /// Where the report (report.md, report.html, report.json, figures) goes.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Covariates beside condition in the study report (comma separated; "" for none).
    /// Default: the paper's (nars_total, age, race, gender, education) that the export
    /// has values for; text columns such as race are factors.
    #[arg(long, value_delimiter = ',')]
    covariates: Option<Vec<String>>,
    /// Only these domains of the study export (comma separated; default: each one).
    #[arg(long, value_delimiter = ',')]
    domain: Vec<String>,

    /// Fit one model to this tidy CSV instead of writing a study report.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// The response column (with --csv).
    #[arg(long, requires = "csv")]
    response: Option<String>,
    /// Fixed-effect columns, comma separated (with --csv); text columns become factors;
    /// `a:b` is the interaction of main effects a and b (R's `a * b` is `a,b,a:b`).
    #[arg(long, value_delimiter = ',', requires = "csv")]
    fixed: Vec<String>,
    /// The grouping column that gets a random intercept (with --csv).
    #[arg(long, requires = "csv", default_value = "participant")]
    random: String,
    /// Columns to treat as factors although their values are numbers (with --csv).
    #[arg(long, value_delimiter = ',', requires = "csv")]
    factor: Vec<String>,
    /// The factor compared pairwise (with --csv; default: the first factor in --fixed).
    #[arg(long, requires = "csv")]
    pairwise: Option<String>,
    /// Print the F tests, contrasts and coefficients as JSON (with --csv).
    #[arg(long, requires = "csv")]
    json: bool,

    /// Reference level: LEVEL (of condition, or with --csv of the first fixed factor)
    /// or COLUMN=LEVEL.
    #[arg(long)]
    reference: Option<String>,
    /// Adjustment of the pairwise p-values.
    #[arg(long, value_enum, default_value_t = AdjustArg::Holm)]
    adjust: AdjustArg,
    /// Fit by maximum likelihood instead of REML.
    #[arg(long)]
    ml: bool,
    /// Kenward-Roger's df and adjusted covariance instead of Satterthwaite's (with
    /// --csv; REML only).
    #[arg(long, requires = "csv", conflicts_with = "ml")]
    kenward_roger: bool,
}

/// `--adjust` values.
#[derive(Clone, Copy, Debug, ValueEnum)]
enum AdjustArg {
    /// Holm's step-down Bonferroni.
    Holm,
    /// Tukey's studentized range.
    Tukey,
    /// No adjustment.
    None,
}

impl From<AdjustArg> for Adjust {
    fn from(value: AdjustArg) -> Self {
        match value {
            AdjustArg::Holm => Adjust::Holm,
            AdjustArg::Tukey => Adjust::Tukey,
            AdjustArg::None => Adjust::None,
        }
    }
}

/// Runs `analyze`.
pub fn run(args: AnalyzeArgs) -> anyhow::Result<()> {
    let method = if args.ml { Method::Ml } else { Method::Reml };
    if let Some(csv) = &args.csv {
        return fit_csv(csv, &args, method);
    }
    let Some(out) = args.out.clone() else {
        bail!("--out REPORT_DIR is required for the study report (where it is written)");
    };
    let export_dir = match (&args.export_dir, &args.data_dir) {
        (Some(export), _) => export.clone(),
        (None, Some(data)) => {
            let export = out.join("export");
            // The report's tables need no voices.
            super::study::export_logs(data, &export, tamer_study::export::Recordings::Exclude)?;
            export
        }
        (None, None) => bail!("give EXPORT_DIR, --data-dir DIR or --csv FILE"),
    };
    let reference = match args.reference.as_deref().map(|r| r.split_once('=')) {
        Some(Some(("condition", level))) => Some(level.to_owned()),
        Some(Some((column, _))) => {
            bail!("--reference {column}=...: the study report only sets condition's reference")
        }
        Some(None) => args.reference.clone(),
        None => None,
    };
    let options = ReportOptions {
        covariates: match args.covariates {
            None => Covariates::PaperDefaults,
            Some(columns) => {
                Covariates::Chosen(columns.into_iter().filter(|c| !c.is_empty()).collect())
            }
        },
        reference,
        adjust: args.adjust.into(),
        method,
        domains: args.domain,
    };
    let report = write_report(&export_dir, &out, &options)
        .with_context(|| format!("analysing the study export in {}", export_dir.display()))?;
    if !report.covariates_left_out.is_empty() {
        println!(
            "covariates: {} (left out, no values in the export: {})",
            if report.covariates.is_empty() {
                "none".to_owned()
            } else {
                report.covariates.join(", ")
            },
            report.covariates_left_out.join(", ")
        );
    }
    for outcome in report.outcomes.iter().chain(&report.combined) {
        match (&outcome.model, &outcome.error) {
            (Some(model), _) => {
                let tests: Vec<String> = ["condition", "domain:condition"]
                    .iter()
                    .filter_map(|term| model.anova.iter().find(|r| r.term == *term))
                    .map(|row| {
                        format!(
                            "{} F({}, {:.2}) = {:.3}, p = {}, partial eta^2 = {:.3}",
                            row.term,
                            row.test.num_df,
                            row.test.den_df,
                            row.test.f,
                            tamer_analysis::p_text(row.test.p),
                            row.eta2_partial
                        )
                    })
                    .collect();
                println!(
                    "{} / {}: {}; R^2 marginal {:.3}, conditional {:.3}",
                    outcome.domain,
                    outcome.outcome,
                    tests.join("; "),
                    model.r_squared.marginal,
                    model.r_squared.conditional
                );
                for warning in &model.warnings {
                    eprintln!(
                        "warning: {} / {}: {warning}",
                        outcome.domain, outcome.outcome
                    );
                }
            }
            (None, Some(error)) => {
                eprintln!(
                    "warning: {} / {} not fitted: {error}",
                    outcome.domain, outcome.outcome
                )
            }
            (None, None) => {}
        }
    }
    for curves in &report.learning_curves {
        println!(
            "{}: learning curves of {} condition(s) in {}",
            curves.domain,
            curves.curves.len(),
            curves.figures.join(", ")
        );
    }
    println!("report: {}", out.join("report.html").display());
    Ok(())
}

fn fit_csv(csv: &Path, args: &AnalyzeArgs, method: Method) -> anyhow::Result<()> {
    let response = args
        .response
        .clone()
        .context("--response COLUMN is required with --csv")?;
    if args.fixed.is_empty() {
        bail!("--fixed COLUMN[,COLUMN...] is required with --csv");
    }
    let table = Table::read_csv(csv)?;
    let references = match args.reference.as_deref() {
        None => vec![],
        Some(r) => match r.split_once('=') {
            Some((column, level)) => vec![(column.to_owned(), level.to_owned())],
            None => {
                let first_factor = args
                    .fixed
                    .iter()
                    .find(|c| {
                        args.factor.contains(c)
                            || table.column_index(c, "").is_ok_and(|i| {
                                table.rows.iter().any(|row| row[i].parse::<f64>().is_err())
                            })
                    })
                    .context("--reference LEVEL needs a factor among --fixed; use COLUMN=LEVEL")?;
                vec![(first_factor.clone(), r.to_owned())]
            }
        },
    };
    let spec = ModelSpec {
        response,
        fixed: args.fixed.clone(),
        group: args.random.clone(),
        factors: args.factor.clone(),
        references,
    };
    let design = Design::build(&table, &spec)?;
    let mut fit = LmmFit::fit(design, method)?;
    if args.kenward_roger {
        fit.use_kenward_roger()?;
    }
    let summary = ModelSummary::new(&fit, args.pairwise.as_deref(), args.adjust.into());
    if args.pairwise.is_some() && summary.contrasts.is_empty() {
        bail!(
            "--pairwise {}: not a factor among the fixed effects",
            args.pairwise.as_deref().unwrap_or_default()
        );
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", to_markdown(&summary.blocks()));
        for warning in &summary.warnings {
            eprintln!("warning: {warning}");
        }
    }
    Ok(())
}
