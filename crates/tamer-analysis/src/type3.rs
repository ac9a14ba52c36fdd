//! The Type III hypotheses of each fixed term, as lmerTest constructs them for a
//! treatment-coded model (`get_contrasts_type3` -> `extract_contrasts_type3`), so that
//! the F tests, and in unbalanced data their combined Satterthwaite df, are lmerTest's.
//!
//! 1. The "complete" design `rdX`: the intercept and, per term, every level's (every
//!    cell's) indicator, numeric variables as they are (`model.matrix(~ 0 + term)` per
//!    term, lmerTest's `get_rdX`).
//! 2. `L = zapsmall(t(ginv(X) rdX))`: row `r` expresses `rdX`'s column `r` in `X`'s
//!    columns.
//! 3. From the highest-order term down, each term's columns of `L` are replaced by their
//!    residuals (over all rows of `L`) after regression on the columns of the terms that
//!    contain it (`a` is contained in `a:b` when `a`'s variables are a proper subset of
//!    `a:b`'s and both have the same numeric variables), then `zapsmall` again.
//! 4. The rows of `L` that are columns of `X` too (same name) are kept, in `X`'s order;
//!    a term's hypothesis has one row per column of the term, the transposed columns of
//!    `L`, without the rows that are zero (sum of absolute values <= 1e-8).
//!
//! In a model without interactions nothing contains anything and each term's hypothesis
//! is "its coefficients are 0". With `domain:condition`, `condition`'s hypothesis is that
//! its levels' means averaged equally over the domains are equal.
use nalgebra::DMatrix;

use crate::design::{Design, TermKind};

/// R's `zapsmall(x)` with the default 7 digits (R 4.2's): rounds every entry to
/// `7 - log10(max |x|)` decimal places (at least 0), a number that `round` takes to the
/// nearest integer.
pub(crate) fn zapsmall(m: &mut DMatrix<f64>) {
    let mx = m.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let digits = if mx > 0.0 {
        (7.0 - mx.log10()).max(0.0)
    } else {
        7.0
    };
    let digits = (digits + 0.5).floor();
    let scale = 10f64.powf(digits);
    m.apply(|v| *v = (*v * scale).round() / scale);
}

/// Least-squares coefficients `A+ B` with the pseudo-inverse by SVD at a relative
/// tolerance (MASS's `ginv` uses `sqrt(eps)`).
fn ginv_solve(a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64) -> DMatrix<f64> {
    let svd = a.clone().svd(true, true);
    let eps = svd.singular_values.max() * tol;
    svd.pseudo_inverse(eps)
        .map(|inv| inv * b)
        .unwrap_or_else(|_| DMatrix::zeros(a.ncols(), b.ncols()))
}

/// One column of `rdX` and the column of `X` it equals, if any.
struct FullColumn {
    values: Vec<f64>,
    in_x: Option<usize>,
}

/// A term's full columns (every level, every cell) and, for each, the column of `X`.
fn full_columns(design: &Design, term: usize) -> Vec<FullColumn> {
    let x = &design.x;
    let n = design.n();
    let t = &design.terms[term];
    match &t.kind {
        TermKind::Numeric => vec![FullColumn {
            values: x.column(t.columns.start).iter().copied().collect(),
            in_x: Some(t.columns.start),
        }],
        TermKind::Factor { .. } => {
            let reference = (0..n)
                .map(|i| 1.0 - t.columns.clone().map(|c| x[(i, c)]).sum::<f64>())
                .collect();
            std::iter::once(FullColumn {
                values: reference,
                in_x: None,
            })
            .chain(t.columns.clone().map(|c| FullColumn {
                values: x.column(c).iter().copied().collect(),
                in_x: Some(c),
            }))
            .collect()
        }
        TermKind::Interaction { of } => {
            // The product of the components' full columns, the first varying fastest;
            // a product is a column of X when no factor in it is at its reference, and
            // then it is the next of X's columns of this term in the same order.
            let mut cells: Vec<(Vec<f64>, bool)> = vec![(vec![1.0; n], true)];
            for &c in of {
                let own = full_columns(design, c);
                cells = own
                    .iter()
                    .flat_map(|col| {
                        cells.iter().map(move |(v, in_x)| {
                            let product = v.iter().zip(&col.values).map(|(a, b)| a * b);
                            (product.collect(), *in_x && col.in_x.is_some())
                        })
                    })
                    .collect();
            }
            let mut next = t.columns.start;
            cells
                .into_iter()
                .map(|(values, in_x)| FullColumn {
                    values,
                    in_x: in_x.then(|| {
                        next += 1;
                        next - 1
                    }),
                })
                .collect()
        }
    }
}

/// The variables of a term and those of them that are numeric.
fn variables(design: &Design, term: usize) -> (Vec<usize>, Vec<usize>) {
    let vars = match &design.terms[term].kind {
        TermKind::Interaction { of } => of.clone(),
        _ => vec![term],
    };
    let numeric = vars
        .iter()
        .copied()
        .filter(|&v| matches!(design.terms[v].kind, TermKind::Numeric))
        .collect();
    (vars, numeric)
}

/// lmerTest's `term_contain`: `inner` is contained in `outer`.
fn contained(design: &Design, inner: usize, outer: usize) -> bool {
    let (vi, ni) = variables(design, inner);
    let (vo, no) = variables(design, outer);
    vi.iter().all(|v| vo.contains(v)) && vo.len() > vi.len() && ni == no
}

/// Each term's Type III hypothesis matrix (rows: hypotheses, columns: coefficients), in
/// the order of `design.terms`.
pub(crate) fn type3_hypotheses(design: &Design) -> Vec<DMatrix<f64>> {
    let x = &design.x;
    let (n, p) = (design.n(), design.p());
    let mut columns = vec![FullColumn {
        values: vec![1.0; n],
        in_x: Some(0),
    }];
    for t in 0..design.terms.len() {
        columns.extend(full_columns(design, t));
    }
    let rd_x = DMatrix::from_fn(n, columns.len(), |i, j| columns[j].values[i]);
    let mut l = ginv_solve(x, &rd_x, f64::EPSILON.sqrt()).transpose();
    zapsmall(&mut l);

    let degree = |t: usize| variables(design, t).0.len();
    let mut order: Vec<usize> = (0..design.terms.len()).collect();
    order.sort_by_key(|&t| std::cmp::Reverse(degree(t)));
    for &t in &order {
        let containing: Vec<usize> = (0..design.terms.len())
            .filter(|&u| contained(design, t, u))
            .flat_map(|u| design.terms[u].columns.clone())
            .collect();
        if containing.is_empty() {
            continue;
        }
        let own = design.terms[t].columns.clone();
        let z = l.select_columns(&containing);
        let y = l.columns(own.start, own.len()).into_owned();
        let mut residual = &y - &z * ginv_solve(&z, &y, 1e-7);
        zapsmall(&mut residual);
        l.columns_mut(own.start, own.len()).copy_from(&residual);
    }

    // Row of L for each column of X, in X's order.
    let mut row_of = vec![0; p];
    for (r, c) in columns.iter().enumerate() {
        if let Some(j) = c.in_x {
            row_of[j] = r;
        }
    }
    let l = l.select_rows(&row_of);
    design
        .terms
        .iter()
        .map(|term| {
            let rows: Vec<Vec<f64>> = term
                .columns
                .clone()
                .map(|c| l.column(c).iter().copied().collect::<Vec<f64>>())
                .filter(|row| row.iter().map(|v| v.abs()).sum::<f64>() > 1e-8)
                .collect();
            DMatrix::from_fn(rows.len(), p, |i, j| rows[i][j])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zapsmall_rounds_to_seven_significant_digits_of_the_largest() {
        // zapsmall(c(1/3, 1e-12, 2)) rounds to 7 - log10(2) = 6.7, so 7 decimals:
        // 0.3333333 0.0000000 2.0000000
        let mut m = DMatrix::from_row_slice(1, 3, &[1.0 / 3.0, 1e-12, 2.0]);
        zapsmall(&mut m);
        assert_eq!(m[(0, 1)], 0.0);
        assert!((m[(0, 0)] - 0.3333333).abs() < 1e-15);
        // zapsmall(c(123.456789, 0.001)): 7 - 2.09 = 4.9, so 5 decimals: 123.45679 0.00100
        let mut m = DMatrix::from_row_slice(1, 2, &[123.456789, 0.001]);
        zapsmall(&mut m);
        assert!((m[(0, 0)] - 123.45679).abs() < 1e-12 && (m[(0, 1)] - 0.001).abs() < 1e-15);
    }
}
