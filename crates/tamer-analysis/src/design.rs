//! From a tidy table and a model formula to the fixed-effects design matrix `X`, the
//! response `y` and the grouping of rows, in R's conventions: treatment coding
//! (`contr.treatment`) with the first level (or a chosen one) as reference, an
//! intercept, main effects only, and rows with a missing value dropped.
use nalgebra::{DMatrix, DVector};

use crate::error::{AnalysisError, Result};
use crate::table::{Table, is_missing};

/// A model to fit: `response ~ fixed[0] + fixed[1] + ... + (1 | group)`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ModelSpec {
    /// The response column (numeric).
    pub response: String,
    /// Fixed-effect columns, each a main effect, in formula order.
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
    /// The fixed terms in formula order.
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
        let fixed: Vec<usize> = spec
            .fixed
            .iter()
            .map(|name| table.column_index(name, hint))
            .collect::<Result<_>>()?;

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
        for (name, &index) in spec.fixed.iter().zip(&fixed) {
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
        for (name, _) in &spec.references {
            if !spec.fixed.contains(name) {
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

fn used_rows_numeric(table: &Table, rows: &[usize], index: usize) -> bool {
    rows.iter()
        .all(|&r| table.rows[r][index].parse::<f64>().is_ok())
}

fn any_used_numeric(table: &Table, rows: &[usize], index: usize) -> bool {
    rows.iter()
        .any(|&r| table.rows[r][index].parse::<f64>().is_ok())
}
