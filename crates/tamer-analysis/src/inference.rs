//! Tests on a fitted model, as lmerTest computes them: t tests of one contrast
//! (`contest1D`), F tests of several (`contestMD`), the Type III ANOVA table, the
//! coefficient table, and pairwise comparisons of a factor's levels with Holm or
//! Tukey adjustment.
//!
//! Satterthwaite's denominator df of a contrast `l`: `df = 2 (l'Cl)^2 / (g'Ag)` with
//! `C = Var(beta)`, `g` the gradient of `l'Cl` in `(theta, sigma)` and `A` their
//! asymptotic covariance ([`crate::varpar`]). For a multi-row `L`, lmerTest
//! eigen-decomposes `L C L' = P D P'`, tests the rotated rows `P'L` (independent t
//! statistics with dfs `nu_m`) and combines them: `F = sum_m t_m^2 / q` and
//! `ddf = 2E / (E - q)` with `E = sum nu_m / (nu_m - 2)` (or 2 if any `nu_m <= 2`).
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use statrs::distribution::{ContinuousCDF, FisherSnedecor, StudentsT};

use crate::design::TermKind;
use crate::lmm::LmmFit;
use crate::ptukey::ptukey_upper;
use crate::type3::type3_hypotheses;

/// A t test of one linear combination `l' beta`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TTest {
    /// `l' beta`.
    pub estimate: f64,
    /// `sqrt(l' C l)`.
    pub std_error: f64,
    /// Satterthwaite's degrees of freedom.
    pub df: f64,
    /// `estimate / std_error`.
    pub t: f64,
    /// Two-sided p-value.
    pub p: f64,
}

/// An F test of `L beta = 0`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct FTest {
    /// The F statistic.
    pub f: f64,
    /// Numerator df (the rank of `L`).
    pub num_df: f64,
    /// Satterthwaite's denominator df.
    pub den_df: f64,
    /// Upper-tail p-value.
    pub p: f64,
}

/// One row of the Type III ANOVA table, with lmerTest's sums of squares and the partial
/// eta squared of the term.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct AnovaRow {
    /// The fixed term tested.
    pub term: String,
    /// Its F test.
    #[serde(flatten)]
    pub test: FTest,
    /// lmerTest's `Sum Sq`: `mean_sq * num_df`.
    pub sum_sq: f64,
    /// lmerTest's `Mean Sq`: `F sigma^2`, with the F before Kenward-Roger's scaling when
    /// that method is in use (as lmerTest does).
    pub mean_sq: f64,
    /// Partial eta squared from the F test, [`eta_squared_partial`] (effectsize's
    /// `F_to_eta2`).
    pub eta2_partial: f64,
}

/// Partial eta squared of a term from its F test: `F df1 / (F df1 + df2)` (what R's
/// effectsize computes for a mixed model's ANOVA table, `F_to_eta2`; with the
/// denominator df of the test, Satterthwaite's or Kenward-Roger's). The share of the
/// variance not explained by the other terms that this term explains, on the scale of
/// the F test.
pub fn eta_squared_partial(f: f64, num_df: f64, den_df: f64) -> f64 {
    f * num_df / (f * num_df + den_df)
}

/// One fixed-effect coefficient with its t test and confidence interval.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Coefficient {
    /// R's name for it (`(Intercept)`, `conditionB`, `age`).
    pub name: String,
    /// Its t test.
    #[serde(flatten)]
    pub test: TTest,
    /// Lower end of the confidence interval (t quantile with Satterthwaite df).
    pub lower: f64,
    /// Upper end.
    pub upper: f64,
}

/// A pairwise comparison of two levels of a factor.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PairwiseContrast {
    /// `"A - B"`, as emmeans labels it.
    pub contrast: String,
    /// The first level.
    pub level_a: String,
    /// The second level.
    pub level_b: String,
    /// The difference `A - B` (of estimated marginal means; in a main-effects model the
    /// difference of the two levels' coefficients) and its t test, unadjusted.
    #[serde(flatten)]
    pub test: TTest,
    /// The p-value after the family-wise adjustment.
    pub p_adjusted: f64,
}

/// Family-wise adjustment of pairwise p-values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Adjust {
    /// Holm's step-down Bonferroni (`p.adjust(method = "holm")`); valid for any
    /// dependence and the default.
    Holm,
    /// Tukey's HSD via the studentized range (`emmeans`' `adjust = "tukey"`:
    /// `ptukey(sqrt(2) |t|, k, df)` with each contrast's own df).
    Tukey,
    /// No adjustment.
    None,
}

pub(crate) fn two_sided_t(t: f64, df: f64) -> f64 {
    if !df.is_finite() {
        let normal = statrs::distribution::Normal::standard();
        return 2.0 * normal.sf(t.abs());
    }
    StudentsT::new(0.0, 1.0, df)
        .map(|d| 2.0 * d.sf(t.abs()))
        .unwrap_or(f64::NAN)
}

fn quad(l: &DVector<f64>, m: &DMatrix<f64>) -> f64 {
    l.dot(&(m * l))
}

impl LmmFit {
    /// t test of `l' beta = 0` (lmerTest's `contest1D`), with Satterthwaite's df or,
    /// after [`LmmFit::use_kenward_roger`], Kenward-Roger's.
    pub fn contest_1d(&self, l: &DVector<f64>) -> TTest {
        if let Some(kr) = &self.kenward_roger {
            return kr.t_test(self, l);
        }
        let estimate = l.dot(&self.beta);
        let var = quad(l, &self.vcov);
        let g = nalgebra::Vector2::new(
            quad(l, &self.varpar.jacobian[0]),
            quad(l, &self.varpar.jacobian[1]),
        );
        let denom = g.dot(&(self.varpar.a * g));
        let df = 2.0 * var * var / denom;
        let std_error = var.sqrt();
        let t = estimate / std_error;
        TTest {
            estimate,
            std_error,
            df,
            t,
            p: two_sided_t(t, df),
        }
    }

    /// F test of `L beta = 0` (lmerTest's `contestMD`: Satterthwaite, or pbkrtest's
    /// `KRmodcomp` after [`LmmFit::use_kenward_roger`]); `L` has one row per hypothesis. Rows that are linearly dependent are dropped (the numerator df
    /// is the rank).
    pub fn contest_md(&self, l: &DMatrix<f64>) -> FTest {
        self.contest_md_unscaled(l).0
    }

    /// [`LmmFit::contest_md`] and the F before Kenward-Roger's scaling (the F itself
    /// with Satterthwaite's df), from which lmerTest computes the mean square.
    fn contest_md_unscaled(&self, l: &DMatrix<f64>) -> (FTest, f64) {
        if let Some(kr) = &self.kenward_roger {
            return kr.f_test(self, l);
        }
        let test = self.contest_md_satterthwaite(l);
        let f = test.f;
        (test, f)
    }

    fn contest_md_satterthwaite(&self, l: &DMatrix<f64>) -> FTest {
        if l.nrows() == 1 {
            return f_from_t(&self.contest_1d(&l.row(0).transpose()));
        }
        let vl = l * &self.vcov * l.transpose();
        let eigen = SymmetricEigen::new(vl);
        let mut order: Vec<usize> = (0..eigen.eigenvalues.len()).collect();
        order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
        let d_max = eigen.eigenvalues[order[0]];
        let tol = (f64::EPSILON.sqrt() * d_max).max(0.0);
        let kept: Vec<usize> = order
            .into_iter()
            .filter(|&k| eigen.eigenvalues[k] > tol)
            .collect();
        let rotated: Vec<DVector<f64>> = kept
            .iter()
            .map(|&k| l.transpose() * eigen.eigenvectors.column(k))
            .collect();
        let q = rotated.len();
        if q == 1 {
            return f_from_t(&self.contest_1d(&rotated[0]));
        }
        let tests: Vec<TTest> = rotated.iter().map(|r| self.contest_1d(r)).collect();
        let f = tests.iter().map(|t| t.t * t.t).sum::<f64>() / q as f64;
        let nu: Vec<f64> = tests.iter().map(|t| t.df).collect();
        let den_df = combine_ddf(&nu);
        FTest {
            f,
            num_df: q as f64,
            den_df,
            p: f_upper(f, q as f64, den_df),
        }
    }

    /// The Type III ANOVA table with Satterthwaite df (`anova(lmerTest::lmer(...))`),
    /// with lmerTest's `Sum Sq` and `Mean Sq` and each term's partial eta squared.
    ///
    /// The hypotheses are lmerTest's for treatment coding (the `type3` module): without
    /// interactions, each term's coefficients are zero; a term inside an interaction is
    /// tested averaged equally over the other factor's levels. For a model with a single
    /// fixed term lmerTest uses the Type I hypotheses (rows of the Doolittle factor of
    /// `X'X`), which test the same thing but rotate the rows and so can change the
    /// combined df in unbalanced data; that is reproduced here too.
    pub fn anova(&self) -> Vec<AnovaRow> {
        let p = self.design.p();
        let single = self.design.terms.len() <= 1 || p <= 1;
        let hypotheses: Vec<DMatrix<f64>> = if single {
            let u = doolittle_upper(&self.design.x);
            self.design
                .terms
                .iter()
                .map(|term| {
                    let mut l = DMatrix::zeros(term.columns.len(), p);
                    for (i, col) in term.columns.clone().enumerate() {
                        l.row_mut(i).copy_from(&u.row(col));
                    }
                    l
                })
                .collect()
        } else {
            type3_hypotheses(&self.design)
        };
        let sigma2 = self.sigma * self.sigma;
        self.design
            .terms
            .iter()
            .zip(hypotheses)
            .map(|(term, l)| {
                let (test, f_unscaled) = self.contest_md_unscaled(&l);
                let mean_sq = f_unscaled * sigma2;
                AnovaRow {
                    term: term.name.clone(),
                    sum_sq: mean_sq * test.num_df,
                    mean_sq,
                    eta2_partial: eta_squared_partial(test.f, test.num_df, test.den_df),
                    test,
                }
            })
            .collect()
    }

    /// Every coefficient with its Satterthwaite t test and a `level` (e.g. 0.95)
    /// confidence interval (lmerTest's `summary` table plus Wald intervals on the t
    /// distribution with the same df).
    pub fn coefficients(&self, level: f64) -> Vec<Coefficient> {
        let p = self.design.p();
        (0..p)
            .map(|k| {
                let mut l = DVector::zeros(p);
                l[k] = 1.0;
                let test = self.contest_1d(&l);
                let half = t_quantile(0.5 + level / 2.0, test.df) * test.std_error;
                Coefficient {
                    name: self.design.coef_names[k].clone(),
                    lower: test.estimate - half,
                    upper: test.estimate + half,
                    test,
                }
            })
            .collect()
    }

    /// All pairwise differences between the levels of factor `term`, in level order
    /// (reference first), `A - B` for `A` before `B`, with p-values adjusted by
    /// `adjust`. `None` if `term` is not a factor of the model.
    ///
    /// Each is the difference of the two levels' estimated marginal means as emmeans
    /// computes them (`pairs(emmeans(fit, ~ term))`): on the reference grid of every
    /// factor's levels, with numeric variables at their mean over the rows used, averaged
    /// with equal weights. Without interactions that is the difference of the two
    /// levels' coefficients (the reference's is 0), whatever the other terms are held
    /// at; where `term` is in an interaction, the interaction's coefficients enter
    /// averaged over the other factor's levels (or at the numeric variable's mean).
    pub fn pairwise(&self, term: &str, adjust: Adjust) -> Option<Vec<PairwiseContrast>> {
        let index = self.design.terms.iter().position(|t| t.name == term)?;
        let TermKind::Factor { levels } = &self.design.terms[index].kind else {
            return None;
        };
        let mut out = Vec::new();
        for a in 0..levels.len() {
            for b in a + 1..levels.len() {
                let l = self.level_difference(index, a, b);
                let test = self.contest_1d(&l);
                out.push(PairwiseContrast {
                    contrast: format!("{} - {}", levels[a], levels[b]),
                    level_a: levels[a].clone(),
                    level_b: levels[b].clone(),
                    p_adjusted: test.p,
                    test,
                });
            }
        }
        match adjust {
            Adjust::None => {}
            Adjust::Holm => {
                let adjusted = holm(&out.iter().map(|c| c.test.p).collect::<Vec<_>>());
                for (c, p) in out.iter_mut().zip(adjusted) {
                    c.p_adjusted = p;
                }
            }
            Adjust::Tukey => {
                let k = levels.len() as f64;
                for c in &mut out {
                    c.p_adjusted =
                        ptukey_upper(std::f64::consts::SQRT_2 * c.test.t.abs(), k, c.test.df);
                }
            }
        }
        Some(out)
    }
}

impl LmmFit {
    /// The coefficients of `EMM(level a) - EMM(level b)` of factor term `factor` (see
    /// [`LmmFit::pairwise`]): a design column's weight is its average over the
    /// reference grid at level `a` minus that at level `b`. A main effect's column is
    /// the level's indicator; an interaction's is a product of its variables' columns,
    /// whose grid average is the product of each variable's (the factor's own indicator,
    /// `1/levels` for another factor's level, the mean for a numeric variable).
    fn level_difference(&self, factor: usize, a: usize, b: usize) -> DVector<f64> {
        let design = &self.design;
        let mut l = DVector::zeros(design.p());
        let own = |level: usize| (level > 0).then(|| level - 1);
        let mut add = |col: usize, position: Option<usize>, weight: f64| {
            if position == own(a) {
                l[col] += weight;
            }
            if position == own(b) {
                l[col] -= weight;
            }
        };
        let main = &design.terms[factor];
        for (k, col) in main.columns.clone().enumerate() {
            add(col, Some(k), 1.0);
        }
        for term in &design.terms {
            let TermKind::Interaction { of } = &term.kind else {
                continue;
            };
            if !of.contains(&factor) {
                continue;
            }
            // Walk the columns in the design's order (the first variable fastest).
            let sizes: Vec<usize> = of.iter().map(|&t| design.terms[t].columns.len()).collect();
            for (k, col) in term.columns.clone().enumerate() {
                let (mut rest, mut weight, mut position) = (k, 1.0, None);
                for (&t, &size) in of.iter().zip(&sizes) {
                    let j = rest % size;
                    rest /= size;
                    let component = &design.terms[t];
                    if t == factor {
                        position = Some(j);
                        continue;
                    }
                    weight *= match &component.kind {
                        TermKind::Factor { levels } => 1.0 / levels.len() as f64,
                        _ => {
                            let c = component.columns.start + j;
                            design.x.column(c).mean()
                        }
                    };
                }
                add(col, position, weight);
            }
        }
        l
    }
}

fn f_from_t(t: &TTest) -> FTest {
    let f = t.t * t.t;
    FTest {
        f,
        num_df: 1.0,
        den_df: t.df,
        p: f_upper(f, 1.0, t.df),
    }
}

pub(crate) fn f_upper(f: f64, num_df: f64, den_df: f64) -> f64 {
    FisherSnedecor::new(num_df, den_df)
        .map(|d| d.sf(f))
        .unwrap_or(f64::NAN)
}

fn t_quantile(prob: f64, df: f64) -> f64 {
    if !df.is_finite() {
        return statrs::distribution::Normal::standard().inverse_cdf(prob);
    }
    StudentsT::new(0.0, 1.0, df)
        .map(|d| d.inverse_cdf(prob))
        .unwrap_or(f64::NAN)
}

/// lmerTest's `get_Fstat_ddf`: the df of an F made of `q` independent t statistics
/// with dfs `nu` (matching the mean of `F`).
pub fn combine_ddf(nu: &[f64]) -> f64 {
    if nu.len() == 1 {
        return nu[0];
    }
    if nu.windows(2).all(|w| (w[1] - w[0]).abs() < 1e-8) {
        return nu.iter().sum::<f64>() / nu.len() as f64;
    }
    if nu.iter().any(|&v| v <= 2.0) {
        return 2.0;
    }
    let e: f64 = nu.iter().map(|v| v / (v - 2.0)).sum();
    2.0 * e / (e - nu.len() as f64)
}

/// Holm's step-down adjustment (`p.adjust(p, "holm")`).
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let mut out = vec![0.0; m];
    let mut running = 0.0f64;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * p[i]).min(1.0));
        out[i] = running;
    }
    out
}

/// The unit upper-triangular factor `U` of `X'X = U' D U`, computed as lmerTest's
/// `doolittle` does (entries below 1e-6 in magnitude set to 0); its rows are the Type I
/// hypotheses.
fn doolittle_upper(x: &DMatrix<f64>) -> DMatrix<f64> {
    let a = x.transpose() * x;
    let n = a.nrows();
    let eps = 1e-6;
    let mut l = DMatrix::<f64>::identity(n, n);
    let mut u = DMatrix::<f64>::zeros(n, n);
    for i in 0..n {
        for j in 0..n {
            u[(i, j)] = a[(i, j)] - (0..i).map(|k| l[(i, k)] * u[(k, j)]).sum::<f64>();
        }
        for j in i + 1..n {
            let v = a[(j, i)] - (0..i).map(|k| l[(j, k)] * u[(k, i)]).sum::<f64>();
            l[(j, i)] = if u[(i, i)].abs() < eps {
                0.0
            } else {
                v / u[(i, i)]
            };
        }
    }
    l.apply(|v| {
        if v.abs() < eps {
            *v = 0.0
        }
    });
    l.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holm_matches_r() {
        // p.adjust(c(0.01, 0.04, 0.03, 0.005), "holm") = 0.03 0.06 0.06 0.02
        let adjusted = holm(&[0.01, 0.04, 0.03, 0.005]);
        for (a, b) in adjusted.iter().zip([0.03, 0.06, 0.06, 0.02]) {
            assert!((a - b).abs() < 1e-12, "{adjusted:?}");
        }
    }

    #[test]
    fn combined_ddf_of_equal_dfs_is_that_df() {
        assert_eq!(combine_ddf(&[33.0, 33.0, 33.0]), 33.0);
        // E = 10/8 + 20/18 = 2.3611; 2E/(E-2) = 13.077
        assert!((combine_ddf(&[10.0, 20.0]) - 13.076923).abs() < 1e-5);
        assert_eq!(combine_ddf(&[1.5, 20.0]), 2.0);
    }

    #[test]
    fn doolittle_factor_reproduces_the_cross_product() {
        let x = DMatrix::from_row_slice(4, 3, &[1., 0., 1., 1., 1., 0., 1., 0., 0., 1., 1., 1.]);
        let u = doolittle_upper(&x);
        let a = x.transpose() * &x;
        // U' D U = X'X with D = diag of the eliminated pivots: check U is unit upper
        // triangular and that A U^-1 is lower triangular.
        for i in 0..3 {
            assert_eq!(u[(i, i)], 1.0);
            for j in 0..i {
                assert_eq!(u[(i, j)], 0.0);
            }
        }
        let lower = &a * u.try_inverse().unwrap();
        assert!(lower[(0, 1)].abs() < 1e-12 && lower[(0, 2)].abs() < 1e-12);
        assert!(lower[(1, 2)].abs() < 1e-12);
    }
}
