//! The linear mixed model with one random intercept per group, fitted by REML or ML.
//!
//! # Model
//! `y = X beta + Z b + e`, `b ~ N(0, sigma_b^2 I)` (one intercept per group),
//! `e ~ N(0, sigma^2 I)`, so `Var(y) = sigma^2 V(theta)` with `V = I + theta^2 Z Z'` and
//! `theta = sigma_b / sigma` (lme4's relative covariance factor).
//!
//! # Method
//! `V` is block diagonal with blocks `I + theta^2 11'`, whose inverse is
//! `I - c_i 11'` with `c_i = theta^2 / (1 + n_i theta^2)` and whose determinant is
//! `1 + n_i theta^2`. So every quantity below needs only the per-group sums
//! `s_i = X_i' 1`, `t_i = y_i' 1` and the group sizes `n_i`:
//!
//! - `M(theta) = X' V^-1 X = X'X - sum_i c_i s_i s_i'`, `beta(theta) = M^-1 X' V^-1 y`
//!   (generalised least squares, by Cholesky of `M`),
//! - `q(theta) = r' V^-1 r` with `r = y - X beta(theta)` (lme4's penalised RSS),
//! - the profiled criterion (lme4's `devfun`, -2 log-likelihood with `sigma` profiled out):
//!   REML `log|V| + log|M| + (n-p) (1 + log(2 pi q / (n-p)))`,
//!   ML `log|V| + n (1 + log(2 pi q / n))`.
//!
//! The criterion is a function of the single number `theta >= 0`. It is minimised by a
//! scan of `log10 theta` over `[-6, 4]` in steps of 0.1, then Brent's method (R's
//! `fmin`) in the bracket around the best grid point (on the log scale; on `[0, theta_1]`
//! linearly when the best point is the smallest), and finally compared with the
//! boundary `theta = 0`, which is taken when it is as good to within 1e-9. Then
//! `sigma^2 = q / (n - p)` (REML) or `q / n` (ML), `sigma_b = theta sigma`, and
//! `Var(beta) = sigma^2 M^-1`. A fit at `theta = 0` is flagged as a boundary
//! (singular) fit: the data show no between-group variance.
use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

use crate::design::Design;
use crate::error::{AnalysisError, Result};
use crate::kenward_roger::KenwardRoger;
use crate::varpar::VarparCovariance;

/// Restricted (REML, the default of `lme4::lmer`) or full maximum likelihood.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Method {
    /// Restricted maximum likelihood: unbiased variance components; use for inference.
    Reml,
    /// Maximum likelihood: needed to compare models with different fixed effects.
    Ml,
}

/// Per-group sums that the block-diagonal algebra needs.
#[derive(Clone, Debug)]
pub(crate) struct GroupSums {
    /// Group sizes `n_i`.
    pub n: Vec<f64>,
    /// Column sums of `X` per group, `s_i`.
    pub s: Vec<DVector<f64>>,
    /// `X'X`.
    pub xtx: DMatrix<f64>,
}

impl GroupSums {
    pub(crate) fn new(design: &Design) -> Self {
        let groups = design.group_levels.len();
        let p = design.p();
        let mut n = vec![0.0; groups];
        let mut s = vec![DVector::zeros(p); groups];
        for (row, &g) in design.group.iter().enumerate() {
            n[g] += 1.0;
            s[g] += design.x.row(row).transpose();
        }
        Self {
            n,
            s,
            xtx: design.x.transpose() * &design.x,
        }
    }

    /// `c_i = theta^2 / (1 + n_i theta^2)`: the weight of the group mean in `V^-1`.
    pub(crate) fn c(&self, theta: f64) -> Vec<f64> {
        self.n
            .iter()
            .map(|&n| theta * theta / (1.0 + n * theta * theta))
            .collect()
    }
}

/// Everything the criterion needs at one `theta`.
#[derive(Clone, Debug)]
pub(crate) struct Profile {
    /// `M = X' V^-1 X`, factorised.
    pub m_chol: Cholesky<f64, Dyn>,
    /// GLS estimate at this `theta`.
    pub beta: DVector<f64>,
    /// Marginal residuals `y - X beta`.
    pub residuals: DVector<f64>,
    /// Residual sums per group, `e_i = 1' r_i`.
    pub group_residual_sums: Vec<f64>,
    /// `q = r' V^-1 r`.
    pub q: f64,
    /// `log |V|`.
    pub logdet_v: f64,
    /// `log |M|`.
    pub logdet_m: f64,
}

impl Profile {
    /// The profile at `theta`, or `None` where `M` is not positive definite.
    pub(crate) fn at(design: &Design, sums: &GroupSums, theta: f64) -> Option<Self> {
        let c = sums.c(theta);
        let mut m = sums.xtx.clone();
        let mut xty = design.x.transpose() * &design.y;
        let groups = sums.n.len();
        let mut t = vec![0.0; groups];
        for (row, &g) in design.group.iter().enumerate() {
            t[g] += design.y[row];
        }
        for g in 0..groups {
            m.ger(-c[g], &sums.s[g], &sums.s[g], 1.0);
            xty.axpy(-c[g] * t[g], &sums.s[g], 1.0);
        }
        let m_chol = Cholesky::new(m)?;
        let beta = m_chol.solve(&xty);
        let residuals = &design.y - &design.x * &beta;
        let mut e = vec![0.0; groups];
        for (row, &g) in design.group.iter().enumerate() {
            e[g] += residuals[row];
        }
        let q = residuals.norm_squared() - e.iter().zip(&c).map(|(e, c)| c * e * e).sum::<f64>();
        let logdet_v = sums.n.iter().map(|n| (n * theta * theta).ln_1p()).sum();
        let logdet_m = 2.0
            * m_chol
                .l_dirty()
                .diagonal()
                .iter()
                .map(|d| d.ln())
                .sum::<f64>();
        Some(Self {
            m_chol,
            beta,
            residuals,
            group_residual_sums: e,
            q,
            logdet_v,
            logdet_m,
        })
    }

    /// The profiled deviance (lme4's REML criterion or -2 log-likelihood).
    pub(crate) fn criterion(&self, method: Method, n: usize, p: usize) -> f64 {
        let two_pi = 2.0 * std::f64::consts::PI;
        match method {
            Method::Reml => {
                let m = (n - p) as f64;
                self.logdet_v + self.logdet_m + m * (1.0 + (two_pi * self.q / m).ln())
            }
            Method::Ml => {
                let m = n as f64;
                self.logdet_v + m * (1.0 + (two_pi * self.q / m).ln())
            }
        }
    }
}

/// A fitted random-intercept model.
#[derive(Clone, Debug)]
pub struct LmmFit {
    /// The data and terms fitted.
    pub design: Design,
    /// REML or ML.
    pub method: Method,
    /// `sigma_b / sigma` at the optimum.
    pub theta: f64,
    /// Residual standard deviation.
    pub sigma: f64,
    /// Fixed-effect estimates, in the order of `design.coef_names`.
    pub beta: DVector<f64>,
    /// `Var(beta) = sigma^2 (X' V^-1 X)^-1`.
    pub vcov: DMatrix<f64>,
    /// The criterion at the optimum: REML criterion or -2 log-likelihood (as lme4 prints).
    pub deviance: f64,
    /// Whether the group variance is estimated as exactly zero (a singular fit).
    pub boundary: bool,
    /// Predicted random intercepts (BLUPs), one per level of the grouping factor.
    pub random_effects: Vec<f64>,
    /// Conditional residuals `y - X beta - Z b` (lme4's `residuals()`), for the Q-Q plot.
    pub residuals: DVector<f64>,
    /// Asymptotic covariance of `(theta, sigma)` and the Jacobian of `Var(beta)`,
    /// for Satterthwaite's degrees of freedom.
    pub(crate) varpar: VarparCovariance,
    /// Kenward-Roger's adjusted covariance, when chosen instead of Satterthwaite.
    pub(crate) kenward_roger: Option<KenwardRoger>,
}

/// Nakagawa & Schielzeth's (2013) R squared of a mixed model, in Johnson's (2014) form
/// for a random intercept: with `var_fixed` the variance of the fixed part's fitted
/// values `X beta` (R's `var`, divisor `n - 1`), `var_random = sigma_b^2` and
/// `var_residual = sigma^2`,
/// `marginal = var_fixed / (var_fixed + var_random + var_residual)` (what the fixed
/// effects explain) and `conditional = (var_fixed + var_random) / (same)` (fixed
/// effects and participants together), as R's `performance::r2_nakagawa` computes them.
/// At a boundary fit `var_random = 0` and both are equal (performance then gives no
/// conditional value).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct RSquared {
    /// Variance of `X beta` over the rows used.
    pub var_fixed: f64,
    /// Variance of the random intercepts, `sigma_b^2`.
    pub var_random: f64,
    /// Residual variance, `sigma^2`.
    pub var_residual: f64,
    /// Marginal R squared (fixed effects).
    pub marginal: f64,
    /// Conditional R squared (fixed and random effects).
    pub conditional: f64,
}

impl RSquared {
    /// The two ratios from the three variances.
    pub fn from_variances(var_fixed: f64, var_random: f64, var_residual: f64) -> Self {
        let total = var_fixed + var_random + var_residual;
        Self {
            var_fixed,
            var_random,
            var_residual,
            marginal: var_fixed / total,
            conditional: (var_fixed + var_random) / total,
        }
    }
}

/// How the tests get their denominator degrees of freedom.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Ddf {
    /// Satterthwaite's approximation (lmerTest's default).
    Satterthwaite,
    /// Kenward-Roger's: adjusted covariance of `beta` and scaled F (REML fits only).
    KenwardRoger,
}

impl LmmFit {
    /// Fits the model by REML or ML.
    pub fn fit(design: Design, method: Method) -> Result<Self> {
        // With no residual variation there is no error to test against: F would be a ratio
        // of round-off (identical scripted answers once gave F = 2.5e31).
        if reproduced_exactly(&design) {
            return Err(exact_fit_error(&design));
        }
        let sums = GroupSums::new(&design);
        let (n, p) = (design.n(), design.p());
        let criterion = |theta: f64| {
            Profile::at(&design, &sums, theta)
                .map(|prof| prof.criterion(method, n, p))
                .filter(|f| f.is_finite())
                .unwrap_or(f64::INFINITY)
        };
        let theta = optimise_theta(&criterion);
        let profile =
            Profile::at(&design, &sums, theta).ok_or_else(|| AnalysisError::SingularDesign {
                term: design
                    .terms
                    .last()
                    .map(|t| t.name.clone())
                    .unwrap_or_default(),
                detail: "numerically singular at the optimum".to_owned(),
            })?;
        let deviance = profile.criterion(method, n, p);
        let dof = match method {
            Method::Reml => (n - p) as f64,
            Method::Ml => n as f64,
        };
        let sigma = (profile.q / dof).sqrt();
        let m_inv = profile.m_chol.inverse();
        let vcov = &m_inv * (sigma * sigma);
        let random_effects: Vec<f64> = profile
            .group_residual_sums
            .iter()
            .zip(&sums.n)
            .map(|(e, n)| theta * theta * e / (1.0 + n * theta * theta))
            .collect();
        let residuals = DVector::from_iterator(
            n,
            design
                .group
                .iter()
                .enumerate()
                .map(|(row, &g)| profile.residuals[row] - random_effects[g]),
        );
        let varpar = VarparCovariance::new(&sums, &profile, theta, sigma, method);
        Ok(Self {
            beta: profile.beta.clone(),
            design,
            method,
            theta,
            sigma,
            vcov,
            deviance,
            boundary: theta == 0.0,
            random_effects,
            residuals,
            varpar,
            kenward_roger: None,
        })
    }

    /// Switches every test of this fit to Kenward-Roger's adjusted covariance and df
    /// (as `lmerTest` with `ddf = "Kenward-Roger"`); they are defined for REML fits only.
    pub fn use_kenward_roger(&mut self) -> Result<()> {
        if self.method != Method::Reml {
            return Err(AnalysisError::InvalidModel(
                "Kenward-Roger's method is only defined for REML fits; drop --ml".to_owned(),
            ));
        }
        self.kenward_roger = Some(KenwardRoger::new(self));
        Ok(())
    }

    /// The df method in use.
    pub fn ddf(&self) -> Ddf {
        if self.kenward_roger.is_some() {
            Ddf::KenwardRoger
        } else {
            Ddf::Satterthwaite
        }
    }

    /// Standard deviation of the random intercepts, `theta * sigma`.
    pub fn sigma_b(&self) -> f64 {
        self.theta * self.sigma
    }

    /// Intraclass correlation, `sigma_b^2 / (sigma_b^2 + sigma^2)`: the share of the
    /// variance (after the fixed effects) that lies between groups.
    pub fn icc(&self) -> f64 {
        let vb = self.sigma_b().powi(2);
        vb / (vb + self.sigma.powi(2))
    }

    /// What a reader of the results must know: a boundary fit, a Hessian that is not
    /// positive definite (the Satterthwaite df then rest on a pseudo-inverse, as in
    /// lmerTest), rows dropped for missing values.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.boundary {
            out.push(format!(
                "boundary (singular) fit: the variance of the random intercept per `{}` is \
                 estimated as 0, so the model reduces to ordinary least squares",
                self.design.group_name
            ));
        }
        if !self.varpar.nonpositive_hessian_eigenvalues.is_empty() {
            out.push(format!(
                "the deviance's Hessian in (theta, sigma) has eigenvalue(s) {:?} that are not \
                 positive; the Satterthwaite df use its pseudo-inverse (as lmerTest does)",
                self.varpar.nonpositive_hessian_eigenvalues
            ));
        }
        if self.design.rows_dropped > 0 {
            out.push(format!(
                "{} row(s) with a missing value (empty or NA) in a model column were dropped",
                self.design.rows_dropped
            ));
        }
        out
    }

    /// Nakagawa & Schielzeth's marginal and conditional R squared ([`RSquared`]).
    pub fn r_squared(&self) -> RSquared {
        let fitted = &self.design.x * &self.beta;
        let n = fitted.len() as f64;
        let mean = fitted.mean();
        let var_fixed = fitted.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        RSquared::from_variances(var_fixed, self.sigma_b().powi(2), self.sigma.powi(2))
    }

    /// Log-likelihood (restricted for REML), `-deviance / 2`.
    pub fn log_likelihood(&self) -> f64 {
        -0.5 * self.deviance
    }
}

/// Whether the fixed effects plus a free intercept per group reproduce `y` to rounding: the
/// least-squares residual of `y` on `[X | Z]` (by SVD, which copes with the intercept lying in
/// the span of the group columns) is below 1e-10 of `|y|`. Then the REML optimum runs off to
/// `theta = infinity` and the residual variance left is round-off.
fn reproduced_exactly(design: &Design) -> bool {
    let (n, p) = (design.n(), design.p());
    let groups = design.group_levels.len();
    let mut xz = DMatrix::zeros(n, p + groups);
    xz.view_mut((0, 0), (n, p)).copy_from(&design.x);
    for (row, &g) in design.group.iter().enumerate() {
        xz[(row, p + g)] = 1.0;
    }
    let svd = xz.clone().svd(true, true);
    let largest = svd.singular_values.max();
    let Ok(coef) = svd.solve(&design.y, 1e-12 * largest) else {
        return false;
    };
    let residual = &design.y - &xz * coef;
    residual.norm_squared() <= 1e-20 * design.y.norm_squared()
}

/// The error for a response that the model reproduces exactly, saying which case it is.
fn exact_fit_error(design: &Design) -> AnalysisError {
    let y = &design.y;
    let (lo, hi) = (y.min(), y.max());
    let why = if hi - lo <= 1e-12 * hi.abs().max(lo.abs()) {
        format!(
            "`{}` is {lo} in all {} rows used",
            design.response_name(),
            y.len()
        )
    } else {
        format!(
            "the fixed effects and the per-`{}` intercepts reproduce every value of `{}`",
            design.group_name,
            design.response_name()
        )
    };
    AnalysisError::ExactFit {
        response: design.response_name().to_owned(),
        why,
    }
}

/// Minimises a criterion over `theta >= 0` (see the module docs for the method).
fn optimise_theta(criterion: &dyn Fn(f64) -> f64) -> f64 {
    let grid: Vec<f64> = (0..=100).map(|k| -6.0 + 0.1 * k as f64).collect();
    let values: Vec<f64> = grid.iter().map(|&e| criterion(10f64.powf(e))).collect();
    let best = values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(k, _)| k)
        .unwrap_or(0);
    let (theta, value) = if best == 0 {
        brent_min(criterion, 0.0, 10f64.powf(grid[1]), 1e-12)
    } else {
        let hi = grid[(best + 1).min(grid.len() - 1)];
        let (eta, value) = brent_min(
            &|eta: f64| criterion(10f64.powf(eta)),
            grid[best - 1],
            hi,
            1e-10,
        );
        (10f64.powf(eta), value)
    };
    // Within rounding of the optimum, the boundary wins: a variance that changes the
    // criterion by less than 1e-9 is not supported by the data.
    if criterion(0.0) <= value + 1e-9 {
        0.0
    } else {
        theta
    }
}

/// Brent's minimiser on `[a, b]` (golden section with parabolic steps), as R's `fmin`
/// (Brent 1973, "Algorithms for minimization without derivatives", ch. 5).
/// Returns the minimiser and the value there.
pub(crate) fn brent_min(f: &dyn Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> (f64, f64) {
    let golden = 0.5 * (3.0 - 5f64.sqrt());
    let eps = f64::EPSILON.sqrt();
    let (mut a, mut b) = (a, b);
    let mut x = a + golden * (b - a);
    let (mut v, mut w) = (x, x);
    let mut fx = f(x);
    let (mut fv, mut fw) = (fx, fx);
    let (mut d, mut e) = (0.0f64, 0.0f64);
    for _ in 0..500 {
        let xm = 0.5 * (a + b);
        let tol1 = eps * x.abs() + tol / 3.0;
        let tol2 = 2.0 * tol1;
        if (x - xm).abs() <= tol2 - 0.5 * (b - a) {
            break;
        }
        let mut parabolic = false;
        if e.abs() > tol1 {
            let mut r = (x - w) * (fx - fv);
            let mut q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * r;
            q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            } else {
                q = -q;
            }
            r = e;
            e = d;
            if p.abs() < (0.5 * q * r).abs() && p > q * (a - x) && p < q * (b - x) {
                d = p / q;
                let u = x + d;
                if u - a < tol2 || b - u < tol2 {
                    d = if x < xm { tol1 } else { -tol1 };
                }
                parabolic = true;
            }
        }
        if !parabolic {
            e = if x < xm { b - x } else { a - x };
            d = golden * e;
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else if d > 0.0 {
            x + tol1
        } else {
            x - tol1
        };
        let fu = f(u);
        if fu <= fx {
            if u < x {
                b = x;
            } else {
                a = x;
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    (x, fx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn r_squared_is_johnsons_ratio_of_variances() {
        // var_fixed 2, var_random 1, var_residual 1: R2m = 2/4, R2c = 3/4.
        let r2 = RSquared::from_variances(2.0, 1.0, 1.0);
        assert_eq!((r2.marginal, r2.conditional), (0.5, 0.75));
    }

    #[test]
    fn brent_finds_the_minimum_of_a_parabola() {
        let (x, fx) = brent_min(&|x: f64| (x - 0.3).powi(2) + 2.0, -1.0, 2.0, 1e-12);
        assert!((x - 0.3).abs() < 1e-7, "{x}");
        assert!((fx - 2.0).abs() < 1e-14);
    }

    #[test]
    fn brent_stops_at_the_boundary_of_a_monotone_function() {
        let (x, _) = brent_min(&|x: f64| x, 0.0, 1.0, 1e-12);
        assert!(x < 1e-6, "{x}");
    }
}
