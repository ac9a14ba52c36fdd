//! From a tidy table and a model formula to the fixed-effects design matrix `X`, the
//! response `y` and the grouping of rows, in R's conventions: treatment coding
//! (`contr.treatment`) with the first level (or a chosen one) as reference, an
//! intercept, main effects and interactions of them (`a:b`, the columns' products, as
//! `model.matrix` builds them when both main effects are in the model), terms ordered as
//! R orders them (main effects first, then interactions), and rows with a missing value
//! dropped.
use nalgebra::{DMatrix, DVector};

use crate::error::{AnalysisError, Result};
use crate::table::{Table, is_missing};

/// A model to fit: `response ~ fixed[0] + fixed[1] + ... + (1 | group)`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ModelSpec {
    /// The response column (numeric).
    pub response: String,
    /// Fixed effects in formula order: a column name is a main effect; `a:b` (or
    /// `a:b:c`) is the interaction of main effects that must also be listed, so R's
    /// `domain * condition` is `domain`, `condition`, `domain:condition`. As in R, the
    /// interactions come after the main effects in the design, whatever their place here,
    /// and an interaction's variables are in the order of their main effects.
    pub fixed: Vec<String>,
    /// The grouping column that gets a random intercept (e.g. `participant`).
    pub group: String,
    /// Columns to treat as factors even if every value is a number. A column with
    /// any non-numeric value is a factor anyway; a column mixing numbers and text
    /// that is not listed here is an error (it is usually a typo in a numeric column).
    pub factors: Vec<String>,
    /// Reference levels, `(column, level)`; a factor not listed uses its first level
    /// in sorted order, as R does.
    pub references: Vec<(String, String)>,
}

/// How one fixed term enters the design.
#[derive(Clone, Debug, PartialEq)]
pub enum TermKind {
    /// A numeric covariate: one column, the value itself.
    Numeric,
    /// A factor in treatment coding: one 0/1 column per non-reference level.
    Factor {
        /// All levels, reference first, then the others in sorted order.
        levels: Vec<String>,
    },
    /// The interaction of main effects: one column per combination of their columns,
    /// the product of those columns (R's `a:b` beside `a` and `b`; the first variable's
    /// columns vary fastest, as in `model.matrix`).
    Interaction {
        /// Indices into [`Design::terms`] of the main effects it multiplies, in formula
        /// order.
        of: Vec<usize>,
    },
}

/// A fixed term and the design columns it owns.
#[derive(Clone, Debug, PartialEq)]
pub struct Term {
    /// The column name, as in the formula.
    pub name: String,
    /// Numeric or factor.
    pub kind: TermKind,
    /// Indices of its columns in `X` (the intercept is column 0).
    pub columns: std::ops::Range<usize>,
}

/// The fitted model's data: `y`, `X`, the group of each row.
#[derive(Clone, Debug)]
pub struct Design {
    /// The response.
    pub y: DVector<f64>,
    /// The response's column name.
    response_name: String,
    /// The fixed-effects design matrix, intercept first.
    pub x: DMatrix<f64>,
    /// Names of the columns of `X`, in R's style (`(Intercept)`, `conditionB`, `age`).
    pub coef_names: Vec<String>,
    /// The fixed terms in R's order: main effects in formula order, then interactions.
    pub terms: Vec<Term>,
    /// Group index (into `group_levels`) of each row.
    pub group: Vec<usize>,
    /// The grouping factor's column name.
    pub group_name: String,
    /// The grouping factor's levels in sorted order.
    pub group_levels: Vec<String>,
    /// Rows of the table used (after dropping rows with missing values).
    pub rows_used: Vec<usize>,
    /// How many rows were dropped for a missing value.
    pub rows_dropped: usize,
}

impl Design {
    /// Builds the design of `spec` from `table`, checking every column named.
    pub fn build(table: &Table, spec: &ModelSpec) -> Result<Self> {
        let mut seen = std::collections::HashSet::new();
        for name in std::iter::once(&spec.response)
            .chain(&spec.fixed)
            .chain(std::iter::once(&spec.group))
        {
            if !seen.insert(name) {
                return Err(AnalysisError::InvalidModel(format!(
                    "column `{name}` is used twice (response, fixed effects and grouping factor \
                     must be different columns)"
                )));
            }
        }
        let hint = "check the spelling, or the --response/--fixed/--random arguments";
        let response = table.column_index(&spec.response, hint)?;
        let group = table.column_index(&spec.group, hint)?;
        let (mains, interactions): (Vec<&String>, Vec<&String>) =
            spec.fixed.iter().partition(|name| !name.contains(':'));
        let fixed: Vec<usize> = mains
            .iter()
            .map(|name| table.column_index(name, hint))
            .collect::<Result<_>>()?;
        let interactions = interaction_components(&mains, &interactions)?;

        let used: Vec<usize> = std::iter::once(response)
            .chain(fixed.iter().copied())
            .chain(std::iter::once(group))
            .collect();
        for &c in &used {
            if table.rows.iter().all(|row| is_missing(&row[c])) {
                return Err(AnalysisError::EmptyColumn {
                    source_name: table.source_name.clone(),
                    column: table.columns[c].clone(),
                    rows: table.rows.len(),
                    hint: "fill it in, or leave it out of the model".to_owned(),
                });
            }
        }
        let rows_used: Vec<usize> = (0..table.rows.len())
            .filter(|&r| used.iter().all(|&c| !is_missing(&table.rows[r][c])))
            .collect();
        let rows_dropped = table.rows.len() - rows_used.len();
        let n = rows_used.len();
        if n == 0 {
            let names: Vec<&str> = used.iter().map(|&c| table.columns[c].as_str()).collect();
            return Err(AnalysisError::TooFewObservations(format!(
                "{}: none of its {} rows has a value in every column the model uses ({}); each \
                 row has a blank or NA in at least one of them",
                table.source_name,
                table.rows.len(),
                names.join(", ")
            )));
        }

        let y = DVector::from_iterator(
            n,
            rows_used
                .iter()
                .map(|&r| table.number(r, response))
                .collect::<Result<Vec<_>>>()?,
        );

        // Column layout first, then fill.
        let mut terms = Vec::new();
        let mut coef_names = vec!["(Intercept)".to_owned()];
        for (&name, &index) in mains.iter().zip(&fixed) {
            let start = coef_names.len();
            let forced = spec.factors.contains(name);
            let numeric = !forced && used_rows_numeric(table, &rows_used, index);
            if !numeric && !forced && any_used_numeric(table, &rows_used, index) {
                // Mixed numbers and text: name the first non-number.
                let bad = rows_used
                    .iter()
                    .copied()
                    .find(|&r| table.rows[r][index].parse::<f64>().is_err())
                    .unwrap_or(0);
                table.number(bad, index)?;
            }
            let kind = if numeric {
                coef_names.push(name.clone());
                TermKind::Numeric
            } else {
                let mut levels: Vec<String> = rows_used
                    .iter()
                    .map(|&r| table.rows[r][index].clone())
                    .collect();
                levels.sort();
                levels.dedup();
                if levels.len() < 2 {
                    return Err(AnalysisError::SingleLevel {
                        column: name.clone(),
                        level: levels.first().cloned().unwrap_or_default(),
                        rows: n,
                    });
                }
                if let Some((_, reference)) = spec.references.iter().find(|(c, _)| c == name) {
                    let at = levels.iter().position(|l| l == reference).ok_or_else(|| {
                        AnalysisError::UnknownLevel {
                            column: name.clone(),
                            level: reference.clone(),
                            levels: levels.join(", "),
                        }
                    })?;
                    let reference = levels.remove(at);
                    levels.insert(0, reference);
                }
                for level in &levels[1..] {
                    coef_names.push(format!("{name}{level}"));
                }
                TermKind::Factor { levels }
            };
            terms.push(Term {
                name: name.clone(),
                kind,
                columns: start..coef_names.len(),
            });
        }
        for (name, of) in &interactions {
            let start = coef_names.len();
            let mut names = vec![String::new()];
            for &t in of {
                let own = &coef_names[terms[t].columns.clone()];
                // The earlier variables' columns vary fastest.
                names = own
                    .iter()
                    .flat_map(|c| names.iter().map(move |n| join_colon(n, c)))
                    .collect();
            }
            coef_names.extend(names);
            terms.push(Term {
                name: name.clone(),
                kind: TermKind::Interaction { of: of.clone() },
                columns: start..coef_names.len(),
            });
        }
        for (name, _) in &spec.references {
            if !mains.contains(&name) {
                return Err(AnalysisError::InvalidModel(format!(
                    "a reference level is given for `{name}`, which is not a fixed effect"
                )));
            }
        }

        let p = coef_names.len();
        let mut x = DMatrix::zeros(n, p);
        for (i, &r) in rows_used.iter().enumerate() {
            x[(i, 0)] = 1.0;
            for (term, &index) in terms.iter().zip(&fixed) {
                match &term.kind {
                    TermKind::Numeric => x[(i, term.columns.start)] = table.number(r, index)?,
                    TermKind::Factor { levels } => {
                        let cell = &table.rows[r][index];
                        if let Some(k) = levels.iter().skip(1).position(|l| l == cell) {
                            x[(i, term.columns.start + k)] = 1.0;
                        }
                    }
                    TermKind::Interaction { .. } => unreachable!("main effects come first"),
                }
            }
            for term in &terms[fixed.len()..] {
                let TermKind::Interaction { of } = &term.kind else {
                    unreachable!("interactions come last")
                };
                let mut values = vec![1.0];
                for &t in of {
                    let own: Vec<f64> = terms[t].columns.clone().map(|c| x[(i, c)]).collect();
                    values = own
                        .iter()
                        .flat_map(|v| values.iter().map(move |w| w * v))
                        .collect();
                }
                for (k, v) in values.into_iter().enumerate() {
                    x[(i, term.columns.start + k)] = v;
                }
            }
        }

        let mut group_levels: Vec<String> = rows_used
            .iter()
            .map(|&r| table.rows[r][group].clone())
            .collect();
        group_levels.sort();
        group_levels.dedup();
        let group_of: Vec<usize> = rows_used
            .iter()
            .map(|&r| {
                group_levels
                    .binary_search(&table.rows[r][group])
                    .expect("level collected above")
            })
            .collect();

        if group_levels.len() < 2 {
            return Err(AnalysisError::TooFewObservations(format!(
                "grouping factor `{}` has {} level(s); a random intercept needs at least 2 groups",
                spec.group,
                group_levels.len()
            )));
        }

        if n <= p {
            return Err(AnalysisError::TooFewObservations(format!(
                "{n} complete rows for {p} fixed-effect coefficients; the model needs more rows \
                 than coefficients"
            )));
        }
        let design = Self {
            y,
            response_name: spec.response.clone(),
            x,
            coef_names,
            terms,
            group: group_of,
            group_name: spec.group.clone(),
            group_levels,
            rows_used,
            rows_dropped,
        };
        design.check_rank()?;
        Ok(design)
    }

    /// The response's column name.
    pub fn response_name(&self) -> &str {
        &self.response_name
    }

    /// Number of observations.
    pub fn n(&self) -> usize {
        self.y.len()
    }

    /// Number of fixed-effect coefficients.
    pub fn p(&self) -> usize {
        self.x.ncols()
    }

    /// Adds the terms one at a time and names the first whose columns do not raise the
    /// rank of `X`: such a term is aliased with the ones before it (or constant).
    fn check_rank(&self) -> Result<()> {
        let rank = |cols: usize| {
            let sub = self.x.columns(0, cols).into_owned();
            let svd = sub.svd(false, false);
            let max = svd.singular_values.max();
            let tol = max * 1e-9 * (self.n().max(cols) as f64);
            svd.singular_values.iter().filter(|&&s| s > tol).count()
        };
        for term in &self.terms {
            let want = term.columns.end;
            let got = rank(want);
            if got < want {
                let detail = match term.kind {
                    TermKind::Numeric => {
                        "constant or a linear combination of earlier terms".to_owned()
                    }
                    TermKind::Factor { .. } => format!(
                        "confounded with earlier terms ({} of its {} columns are redundant)",
                        want - got,
                        term.columns.len()
                    ),
                    TermKind::Interaction { .. } => format!(
                        "confounded with earlier terms ({} of its {} columns are redundant; a \
                         combination of levels that no row has does this)",
                        want - got,
                        term.columns.len()
                    ),
                };
                return Err(AnalysisError::SingularDesign {
                    term: term.name.clone(),
                    detail,
                });
            }
        }
        Ok(())
    }
}

/// `a:b` joined as R names interaction columns.
fn join_colon(a: &str, b: &str) -> String {
    if a.is_empty() {
        b.to_owned()
    } else {
        format!("{a}:{b}")
    }
}

/// Each interaction as its name (variables in main-effect order, joined by `:`) and the
/// indices of its main effects among `mains`; an interaction of a variable that is not a
/// main effect, of one variable, or given twice is an error.
fn interaction_components(
    mains: &[&String],
    interactions: &[&String],
) -> Result<Vec<(String, Vec<usize>)>> {
    let mut out: Vec<(String, Vec<usize>)> = Vec::new();
    for spec in interactions {
        let mut of = Vec::new();
        for part in spec.split(':') {
            let at = mains.iter().position(|m| *m == part).ok_or_else(|| {
                AnalysisError::InvalidModel(format!(
                    "the interaction `{spec}` needs `{part}` as a main effect too (R's \
                     `a * b` is `a`, `b` and `a:b`); add it to the fixed effects"
                ))
            })?;
            if of.contains(&at) {
                return Err(AnalysisError::InvalidModel(format!(
                    "the interaction `{spec}` names `{part}` twice"
                )));
            }
            of.push(at);
        }
        if of.len() < 2 {
            return Err(AnalysisError::InvalidModel(format!(
                "`{spec}` is not an interaction of two or more main effects"
            )));
        }
        of.sort_unstable();
        let name = of
            .iter()
            .map(|&t| mains[t].as_str())
            .collect::<Vec<_>>()
            .join(":");
        if out.iter().any(|(n, _)| *n == name) {
            return Err(AnalysisError::InvalidModel(format!(
                "the interaction `{name}` is given twice"
            )));
        }
        out.push((name, of));
    }
    // R orders the terms by degree, keeping formula order within a degree.
    out.sort_by_key(|(_, of)| of.len());
    Ok(out)
}

fn used_rows_numeric(table: &Table, rows: &[usize], index: usize) -> bool {
    rows.iter()
        .all(|&r| table.rows[r][index].parse::<f64>().is_ok())
}

fn any_used_numeric(table: &Table, rows: &[usize], index: usize) -> bool {
    rows.iter()
        .any(|&r| table.rows[r][index].parse::<f64>().is_ok())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> Table {
        let rows = [
            ("P1", "a", "x", "1", "10"),
            ("P1", "b", "x", "2", "12"),
            ("P2", "a", "y", "3", "9"),
            ("P2", "b", "y", "5", "15"),
            ("P3", "a", "x", "4", "11"),
            ("P3", "b", "y", "6", "14"),
        ];
        Table {
            source_name: "t.csv".into(),
            columns: ["participant", "condition", "domain", "age", "y"]
                .map(str::to_owned)
                .to_vec(),
            rows: rows
                .iter()
                .map(|r| [r.0, r.1, r.2, r.3, r.4].map(str::to_owned).to_vec())
                .collect(),
        }
    }

    fn spec(fixed: &[&str]) -> ModelSpec {
        ModelSpec {
            response: "y".into(),
            fixed: fixed.iter().map(|f| (*f).to_owned()).collect(),
            group: "participant".into(),
            factors: vec![],
            references: vec![],
        }
    }

    #[test]
    fn an_interaction_is_the_product_of_its_main_effects_after_them() {
        let design =
            Design::build(&table(), &spec(&["age:condition", "condition", "age"])).unwrap();
        assert_eq!(
            design.coef_names,
            ["(Intercept)", "conditionb", "age", "conditionb:age"]
        );
        let names: Vec<&str> = design.terms.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(names, ["condition", "age", "condition:age"]);
        for i in 0..design.n() {
            assert_eq!(design.x[(i, 3)], design.x[(i, 1)] * design.x[(i, 2)]);
        }
    }

    #[test]
    fn bad_interactions_are_named() {
        for (fixed, want) in [
            (
                &["condition", "condition:domain"][..],
                "needs `domain` as a main effect",
            ),
            (
                &["condition", "condition:condition"][..],
                "names `condition` twice",
            ),
            (
                &["condition", "age", "age:condition", "condition:age"][..],
                "given twice",
            ),
        ] {
            let error = Design::build(&table(), &spec(fixed))
                .unwrap_err()
                .to_string();
            assert!(error.contains(want), "{fixed:?}: {error}");
        }
    }
}
