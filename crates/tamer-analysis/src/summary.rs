//! A fitted model's results as plain data (what `--json` prints and the report shows),
//! and the report's document blocks, rendered to Markdown or HTML.
use crate::design::TermKind;
use crate::inference::{Adjust, AnovaRow, Coefficient, PairwiseContrast};
use crate::lmm::{Ddf, LmmFit, Method, RSquared};

/// Everything the report and `--json` say about one fit.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ModelSummary {
    /// In lme4's notation, e.g. `sus ~ condition + age + (1 | participant)`.
    pub formula: String,
    /// REML or ML.
    pub method: Method,
    /// Satterthwaite or Kenward-Roger denominator df.
    pub ddf: Ddf,
    /// Observations used.
    pub n_obs: usize,
    /// Levels of the grouping factor.
    pub n_groups: usize,
    /// `sigma_b / sigma`.
    pub theta: f64,
    /// Residual standard deviation.
    pub sigma: f64,
    /// Random-intercept standard deviation.
    pub sigma_b: f64,
    /// Intraclass correlation.
    pub icc: f64,
    /// REML criterion or -2 log-likelihood.
    pub deviance: f64,
    /// The variance component is at its boundary 0.
    pub boundary: bool,
    /// Type III F tests with Satterthwaite df, sums of squares and partial eta squared.
    pub anova: Vec<AnovaRow>,
    /// Nakagawa & Schielzeth's marginal and conditional R squared.
    pub r_squared: RSquared,
    /// Coefficients with t tests and 95% confidence intervals.
    pub coefficients: Vec<Coefficient>,
    /// The factor compared pairwise (none if the model has no factor).
    pub contrast_term: Option<String>,
    /// The adjustment of the pairwise p-values.
    pub adjust: Adjust,
    /// Pairwise comparisons of `contrast_term`'s levels.
    pub contrasts: Vec<PairwiseContrast>,
    /// What the contrasts are and over which family their p-values are adjusted, in
    /// words (none without contrasts).
    pub contrast_method: Option<String>,
    /// Warnings the reader must see (boundary fit, dropped rows, ...).
    pub warnings: Vec<String>,
}

impl ModelSummary {
    /// Summarises `fit`, comparing the levels of `contrast_term` pairwise (the first
    /// factor among the fixed effects when `None`); the contrasts' family is "this model".
    pub fn new(fit: &LmmFit, contrast_term: Option<&str>, adjust: Adjust) -> Self {
        Self::new_in_scope(fit, contrast_term, adjust, "this model")
    }

    /// [`ModelSummary::new`], naming the contrasts' family `scope` (e.g. "this outcome
    /// and domain") in [`ModelSummary::contrast_method`].
    pub fn new_in_scope(
        fit: &LmmFit,
        contrast_term: Option<&str>,
        adjust: Adjust,
        scope: &str,
    ) -> Self {
        let design = &fit.design;
        let term = contrast_term.map(str::to_owned).or_else(|| {
            design
                .terms
                .iter()
                .find(|t| matches!(t.kind, crate::design::TermKind::Factor { .. }))
                .map(|t| t.name.clone())
        });
        let contrasts = term
            .as_deref()
            .and_then(|t| fit.pairwise(t, adjust))
            .unwrap_or_default();
        let fixed: Vec<&str> = design.terms.iter().map(|t| t.name.as_str()).collect();
        let fixed = if fixed.is_empty() {
            "1".to_owned()
        } else {
            fixed.join(" + ")
        };
        Self {
            formula: format!(
                "{} ~ {fixed} + (1 | {})",
                design.response_name(),
                design.group_name
            ),
            method: fit.method,
            ddf: fit.ddf(),
            n_obs: design.n(),
            n_groups: design.group_levels.len(),
            theta: fit.theta,
            sigma: fit.sigma,
            sigma_b: fit.sigma_b(),
            icc: fit.icc(),
            deviance: fit.deviance,
            boundary: fit.boundary,
            anova: fit.anova(),
            r_squared: fit.r_squared(),
            coefficients: fit.coefficients(0.95),
            contrast_method: term
                .as_deref()
                .filter(|_| !contrasts.is_empty())
                .map(|t| contrast_method(fit, t, adjust, scope)),
            contrast_term: term,
            adjust,
            contrasts,
            warnings: fit.warnings(),
        }
    }

    /// The summary as document blocks (tables of F tests, coefficients, variance
    /// components and contrasts).
    pub fn blocks(&self) -> Vec<Block> {
        let mut out = vec![Block::Paragraph(format!(
            "Model: `{}`, fitted by {} on {} observations from {} groups.",
            self.formula,
            match self.method {
                Method::Reml => "REML",
                Method::Ml => "ML",
            },
            self.n_obs,
            self.n_groups
        ))];
        for w in &self.warnings {
            out.push(Block::Paragraph(format!("**Warning:** {w}.")));
        }
        let ddf = match self.ddf {
            Ddf::Satterthwaite => "Satterthwaite's",
            Ddf::KenwardRoger => "Kenward-Roger's",
        };
        out.push(Block::Paragraph(format!(
            "Type III F tests, {ddf} denominator df (as R's lmerTest; Mean Sq = F sigma^2, \
             Sum Sq = Mean Sq x num df, as lmerTest prints them); partial eta^2 = F num df / \
             (F num df + den df), as R's effectsize computes it from the F test:"
        )));
        out.push(Block::Table {
            header: [
                "term",
                "Sum Sq",
                "Mean Sq",
                "num df",
                "den df",
                "F",
                "p",
                "partial eta^2",
            ]
            .map(str::to_owned)
            .to_vec(),
            rows: self
                .anova
                .iter()
                .map(|r| {
                    vec![
                        r.term.clone(),
                        format!("{:.3}", r.sum_sq),
                        format!("{:.3}", r.mean_sq),
                        format!("{}", r.test.num_df),
                        format!("{:.2}", r.test.den_df),
                        format!("{:.3}", r.test.f),
                        p_text(r.test.p),
                        format!("{:.3}", r.eta2_partial),
                    ]
                })
                .collect(),
        });
        let r2 = &self.r_squared;
        out.push(Block::Paragraph(format!(
            "Marginal R^2 = {:.3} (fixed effects), conditional R^2 = {:.3} (fixed effects and \
             the random intercept): Nakagawa & Schielzeth's, in Johnson's form (variance of \
             the fixed part's fitted values {:.4}, of the random intercept {:.4}, residual \
             {:.4}), as R's performance::r2_nakagawa.",
            r2.marginal, r2.conditional, r2.var_fixed, r2.var_random, r2.var_residual
        )));
        out.push(Block::Paragraph(format!(
            "Fixed effects (treatment coding; 95% CI on the t distribution with {ddf} df):"
        )));
        out.push(Block::Table {
            header: ["coefficient", "estimate", "SE", "df", "t", "p", "95% CI"]
                .map(str::to_owned)
                .to_vec(),
            rows: self
                .coefficients
                .iter()
                .map(|c| {
                    vec![
                        c.name.clone(),
                        format!("{:.3}", c.test.estimate),
                        format!("{:.3}", c.test.std_error),
                        format!("{:.2}", c.test.df),
                        format!("{:.3}", c.test.t),
                        p_text(c.test.p),
                        format!("[{:.3}, {:.3}]", c.lower, c.upper),
                    ]
                })
                .collect(),
        });
        out.push(Block::Table {
            header: ["variance component", "SD", "variance"]
                .map(str::to_owned)
                .to_vec(),
            rows: vec![
                vec![
                    "random intercept".to_owned(),
                    format!("{:.4}", self.sigma_b),
                    format!("{:.4}", self.sigma_b * self.sigma_b),
                ],
                vec![
                    "residual".to_owned(),
                    format!("{:.4}", self.sigma),
                    format!("{:.4}", self.sigma * self.sigma),
                ],
            ],
        });
        out.push(Block::Paragraph(format!(
            "Intraclass correlation {:.3}; {} {:.3}.",
            self.icc,
            match self.method {
                Method::Reml => "REML criterion",
                Method::Ml => "-2 log-likelihood",
            },
            self.deviance
        )));
        if let Some(method) = &self.contrast_method {
            out.push(Block::Paragraph(format!("{method}:")));
            out.push(Block::Table {
                header: ["contrast", "estimate", "SE", "df", "t", "p", "p adjusted"]
                    .map(str::to_owned)
                    .to_vec(),
                rows: self
                    .contrasts
                    .iter()
                    .map(|c| {
                        vec![
                            c.contrast.clone(),
                            format!("{:.3}", c.test.estimate),
                            format!("{:.3}", c.test.std_error),
                            format!("{:.2}", c.test.df),
                            format!("{:.3}", c.test.t),
                            p_text(c.test.p),
                            p_text(c.p_adjusted),
                        ]
                    })
                    .collect(),
            });
        }
        out
    }
}

/// The sentence that says what the pairwise contrasts of `term` are and how their
/// p-values are adjusted, from what [`LmmFit::pairwise`] does for this design.
fn contrast_method(fit: &LmmFit, term: &str, adjust: Adjust, scope: &str) -> String {
    let design = &fit.design;
    let index = design.terms.iter().position(|t| t.name == term);
    let k = index
        .and_then(|i| match &design.terms[i].kind {
            TermKind::Factor { levels } => Some(levels.len()),
            _ => None,
        })
        .unwrap_or(0);
    let m = k * k.saturating_sub(1) / 2;
    let (mut factors, mut numerics) = (Vec::new(), Vec::new());
    for t in &design.terms {
        if let TermKind::Interaction { of } = &t.kind
            && index.is_some_and(|i| of.contains(&i))
        {
            for &o in of.iter().filter(|&&o| Some(o) != index) {
                let other = &design.terms[o];
                let list = match other.kind {
                    TermKind::Numeric => &mut numerics,
                    _ => &mut factors,
                };
                let name = format!("`{}`", other.name);
                if !list.contains(&name) {
                    list.push(name);
                }
            }
        }
    }
    let what = if factors.is_empty() && numerics.is_empty() {
        "each is the difference of the two levels' coefficients (the reference level's is 0), \
         which does not depend on the values the other terms are held at (emmeans: numeric \
         covariates at their mean, factor covariates averaged equally over their levels)"
            .to_owned()
    } else {
        let mut parts = Vec::new();
        if !factors.is_empty() {
            parts.push(format!(
                "averaged with equal weights over the levels of {}",
                factors.join(", ")
            ));
        }
        if !numerics.is_empty() {
            parts.push(format!(
                "taken with {} at its mean over the rows used",
                numerics.join(", ")
            ));
        }
        format!(
            "`{term}` interacts with other terms, so each difference is {} (the \
             interaction's coefficients enter; the other covariates cancel out)",
            parts.join(" and ")
        )
    };
    let df = match fit.ddf() {
        Ddf::Satterthwaite => "its own Satterthwaite df",
        Ddf::KenwardRoger => "its own Kenward-Roger df and adjusted standard error",
    };
    let family = format!(
        "the family of the {m} pairwise comparisons of `{term}`'s {k} levels within {scope}"
    );
    let adjusted = match adjust {
        Adjust::Holm => format!("Holm-adjusted over {family}"),
        Adjust::Tukey => format!(
            "Tukey-adjusted (studentized range of {k} means at each contrast's own df, as \
             emmeans' adjust = \"tukey\") over {family}"
        ),
        Adjust::None => format!("not adjusted ({m} comparisons within {scope})"),
    };
    format!(
        "Pairwise differences of `{term}`'s estimated marginal means, as R's emmeans computes \
         them from this treatment-coded fit: {what}. Each is a t test with {df}; the p-values \
         are {adjusted}"
    )
}

/// A p-value as the tables print it (4 decimals, or scientific below 0.001).
pub fn p_text(p: f64) -> String {
    if p.is_nan() {
        "NA".to_owned()
    } else if p < 0.001 {
        format!("{p:.2e}")
    } else {
        format!("{p:.4}")
    }
}

/// A piece of the report.
#[derive(Clone, Debug, PartialEq)]
pub enum Block {
    /// A heading of level 1-4.
    Heading(u8, String),
    /// A paragraph; `` `code` `` and `**bold**` are the only markup.
    Paragraph(String),
    /// A table with a header row.
    Table {
        /// Column titles.
        header: Vec<String>,
        /// Cells, row by row.
        rows: Vec<Vec<String>>,
    },
    /// A figure: the PNG shown, the SVG linked, both relative to the report.
    Figure {
        /// The PNG file name.
        png: String,
        /// The SVG file name.
        svg: String,
        /// The caption.
        caption: String,
    },
}

/// Renders blocks as GitHub-flavoured Markdown.
pub fn to_markdown(blocks: &[Block]) -> String {
    let mut out = String::new();
    for block in blocks {
        match block {
            Block::Heading(level, text) => {
                out.push_str(&format!("{} {text}\n\n", "#".repeat(*level as usize)))
            }
            Block::Paragraph(text) => out.push_str(&format!("{text}\n\n")),
            Block::Table { header, rows } => {
                out.push_str(&format!("| {} |\n", header.join(" | ")));
                out.push_str(&format!("|{}\n", "---|".repeat(header.len())));
                for row in rows {
                    out.push_str(&format!("| {} |\n", row.join(" | ")));
                }
                out.push('\n');
            }
            Block::Figure { png, svg, caption } => out.push_str(&format!(
                "![{caption}]({png})\n\n*{caption}* ([SVG]({svg}))\n\n"
            )),
        }
    }
    out
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The paragraph markup (`` `code` ``, `**bold**`) as HTML, text escaped.
fn inline_html(text: &str) -> String {
    let mut out = String::new();
    for (i, part) in escape(text).split('`').enumerate() {
        if i % 2 == 1 {
            out.push_str(&format!("<code>{part}</code>"));
        } else {
            for (j, piece) in part.split("**").enumerate() {
                if j % 2 == 1 {
                    out.push_str(&format!("<strong>{piece}</strong>"));
                } else {
                    out.push_str(piece);
                }
            }
        }
    }
    out
}

/// Renders blocks as one self-contained HTML page (styles inline; figures are the
/// files beside it).
pub fn to_html(title: &str, blocks: &[Block]) -> String {
    let mut out = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n\
         <style>body{{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em}}\
         table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #bbb;padding:.2em .6em;\
         text-align:right}}td:first-child,th:first-child{{text-align:left}}img{{max-width:100%}}\
         figure{{display:inline-block;margin:.5em}}</style>\n</head>\n<body>\n",
        escape(title)
    );
    for block in blocks {
        match block {
            Block::Heading(level, text) => {
                out.push_str(&format!("<h{level}>{}</h{level}>\n", inline_html(text)))
            }
            Block::Paragraph(text) => out.push_str(&format!("<p>{}</p>\n", inline_html(text))),
            Block::Table { header, rows } => {
                out.push_str("<table>\n<tr>");
                for h in header {
                    out.push_str(&format!("<th>{}</th>", escape(h)));
                }
                out.push_str("</tr>\n");
                for row in rows {
                    out.push_str("<tr>");
                    for cell in row {
                        out.push_str(&format!("<td>{}</td>", escape(cell)));
                    }
                    out.push_str("</tr>\n");
                }
                out.push_str("</table>\n");
            }
            Block::Figure { png, svg, caption } => out.push_str(&format!(
                "<figure><img src=\"{}\" alt=\"{}\"><figcaption>{} (<a href=\"{}\">SVG</a>)\
                 </figcaption></figure>\n",
                escape(png),
                escape(caption),
                escape(caption),
                escape(svg)
            )),
        }
    }
    out.push_str("</body>\n</html>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markdown_and_html_render_the_same_table() {
        let blocks = vec![
            Block::Heading(2, "F tests".into()),
            Block::Paragraph("Model: `y ~ a` **now**".into()),
            Block::Table {
                header: vec!["term".into(), "F".into()],
                rows: vec![vec!["a<b".into(), "4.270".into()]],
            },
        ];
        let md = to_markdown(&blocks);
        assert!(md.contains("## F tests\n"));
        assert!(md.contains("| term | F |\n|---|---|\n| a<b | 4.270 |\n"));
        let html = to_html("t", &blocks);
        assert!(html.contains("<p>Model: <code>y ~ a</code> <strong>now</strong></p>"));
        assert!(html.contains("<td>a&lt;b</td><td>4.270</td>"));
    }

    #[test]
    fn p_values_print_like_a_paper() {
        assert_eq!(p_text(0.01234), "0.0123");
        assert_eq!(p_text(0.0004), "4.00e-4");
        assert_eq!(p_text(f64::NAN), "NA");
    }
}
