//! Kenward-Roger's adjusted covariance of `beta` and denominator df (Kenward & Roger
//! 1997, Biometrics 53, 983-997), as R's pbkrtest computes them (`vcovAdj`,
//! `KRmodcomp`, `Lb_ddf`), which lmerTest calls for `ddf = "Kenward-Roger"`.
//!
//! With `Sigma = sigma_b^2 G_1 + sigma^2 G_2` (`G_1 = ZZ'`, `G_2 = I`) and
//! `Phi = Var(beta)`: `P_i = -X' Sigma^-1 G_i Sigma^-1 X`,
//! `Q_ij = X' Sigma^-1 G_i Sigma^-1 G_j Sigma^-1 X`, the expected information
//! `I_ij = tr(Sigma^-1 G_i Sigma^-1 G_j) - 2 tr(Phi Q_ij) + tr(Phi P_i Phi P_j)`,
//! `W = 2 I^-1`, `U = sum_ij W_ij (Q_ij - P_i Phi P_j)` and the adjusted covariance
//! `Phi_A = Phi + 2 Phi U Phi`. For a hypothesis `L` of rank `q`: `Theta = L'(L Phi L')^-1 L`,
//! `A_1 = sum_ij W_ij tr(Theta Phi P_i Phi) tr(Theta Phi P_j Phi)`,
//! `A_2 = sum_ij W_ij tr(Theta Phi P_i Phi Theta Phi P_j Phi)`, and from them the
//! scaling of `F` and its df (`.KR_adjust` in pbkrtest). Dense `n x n` algebra: fine
//! for studies (hundreds of rows), not meant for tens of thousands.
use nalgebra::{DMatrix, DVector};

use crate::inference::{FTest, TTest};
use crate::lmm::LmmFit;

/// The pieces of Kenward-Roger's method that do not depend on the hypothesis.
#[derive(Clone, Debug)]
pub(crate) struct KenwardRoger {
    /// The adjusted covariance `Phi_A`.
    pub phi_a: DMatrix<f64>,
    /// `P_1, P_2`.
    p: [DMatrix<f64>; 2],
    /// `W = 2 I^-1`.
    w: nalgebra::Matrix2<f64>,
}

impl KenwardRoger {
    pub(crate) fn new(fit: &LmmFit) -> Self {
        let design = &fit.design;
        let n = design.n();
        let (vb, ve) = (fit.sigma_b().powi(2), fit.sigma.powi(2));
        let mut zz = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                if design.group[i] == design.group[j] {
                    zz[(i, j)] = 1.0;
                }
            }
        }
        let sigma = &zz * vb + DMatrix::<f64>::identity(n, n) * ve;
        let sigma_inv = sigma
            .cholesky()
            .map(|c| c.inverse())
            .unwrap_or_else(|| DMatrix::identity(n, n) / ve);
        let phi = &fit.vcov;
        let x = &design.x;
        let tt = &sigma_inv * x;
        let hh = [&zz * &sigma_inv, sigma_inv.clone()];
        let oo = [&hh[0] * x, &hh[1] * x];
        let p: [DMatrix<f64>; 2] = std::array::from_fn(|i| {
            let m = -(oo[i].transpose() * &tt);
            (&m + m.transpose()) * 0.5
        });
        let q = |i: usize, j: usize| oo[i].transpose() * &sigma_inv * &oo[j];
        let mut info = nalgebra::Matrix2::zeros();
        for i in 0..2 {
            for j in i..2 {
                let ktrace = hh[i].transpose().component_mul(&hh[j]).sum();
                let value = ktrace - 2.0 * phi.component_mul(&q(i, j)).sum()
                    + (phi * &p[i]).component_mul(&(&p[j] * phi)).sum();
                info[(i, j)] = value;
                info[(j, i)] = value;
            }
        }
        let eigen = info.symmetric_eigen();
        let w = if eigen.eigenvalues.abs().min() > 1e-10 {
            info.try_inverse().unwrap_or_default() * 2.0
        } else {
            info.pseudo_inverse(1e-10).unwrap_or_default() * 2.0
        };
        let pp = p.len();
        let dim = x.ncols();
        let mut u = DMatrix::<f64>::zeros(dim, dim);
        for i in 0..pp {
            for j in i + 1..pp {
                u += (q(i, j) - &p[i] * phi * &p[j]) * w[(i, j)];
            }
        }
        u = &u + u.transpose();
        for i in 0..pp {
            u += (q(i, i) - &p[i] * phi * &p[i]) * w[(i, i)];
        }
        let phi_a = phi + (phi * u * phi) * 2.0;
        Self { phi_a, p, w }
    }

    /// `A_1`, `A_2` for hypothesis rows `l` (pbkrtest's `.KR_adjust` / `Lb_ddf`).
    fn a1_a2(&self, phi: &DMatrix<f64>, l: &DMatrix<f64>) -> Option<(f64, f64)> {
        let theta = l.transpose() * (l * phi * l.transpose()).try_inverse()? * l;
        let theta_phi = theta * phi;
        let (mut a1, mut a2) = (0.0, 0.0);
        for i in 0..2 {
            for j in i..2 {
                let e = if i == j { 1.0 } else { 2.0 };
                let ui = &theta_phi * &self.p[i] * phi;
                let uj = &theta_phi * &self.p[j] * phi;
                a1 += e * self.w[(i, j)] * ui.trace() * uj.trace();
                a2 += e * self.w[(i, j)] * ui.component_mul(&uj.transpose()).sum();
            }
        }
        Some((a1, a2))
    }

    /// `(df2, F scaling)` for a hypothesis of rank `q`.
    fn df_and_scaling(&self, phi: &DMatrix<f64>, l: &DMatrix<f64>, q: f64) -> Option<(f64, f64)> {
        let (a1, a2) = self.a1_a2(phi, l)?;
        let b = (a1 + 6.0 * a2) / (2.0 * q);
        let g = ((q + 1.0) * a1 - (q + 4.0) * a2) / ((q + 2.0) * a2);
        let denom = 3.0 * q + 2.0 * (1.0 - g);
        let (c1, c2, c3) = (g / denom, (q - g) / denom, (q + 2.0 - g) / denom);
        let mut v0 = 1.0 + c1 * b;
        let v1 = 1.0 - c2 * b;
        let v2 = 1.0 - c3 * b;
        if v0.abs() < 1e-10 {
            v0 = 0.0;
        }
        let x = 1.0 - a2 / q;
        let ratio = if x.abs() < 1e-14 && v1.abs() < 1e-14 {
            1.0
        } else {
            x / v1
        };
        let rho = ratio * ratio * v0 / (q * v2);
        let df2 = 4.0 + (q + 2.0) / (q * rho - 1.0);
        let scaling = if (df2 - 2.0).abs() < 1e-2 {
            1.0
        } else {
            df2 * x / (df2 - 2.0)
        };
        Some((df2, scaling))
    }

    /// The t test of `l' beta` with the adjusted variance and KR df (lmerTest's
    /// `contest1D` with `ddf = "Kenward-Roger"`).
    pub(crate) fn t_test(&self, fit: &LmmFit, l: &DVector<f64>) -> TTest {
        let estimate = l.dot(&fit.beta);
        let var = l.dot(&(&self.phi_a * l));
        let rows = DMatrix::from_row_slice(1, l.len(), l.as_slice());
        let df = self
            .df_and_scaling(&fit.vcov, &rows, 1.0)
            .map_or(f64::NAN, |(df, _)| df);
        let std_error = var.sqrt();
        let t = estimate / std_error;
        TTest {
            estimate,
            std_error,
            df,
            t,
            p: crate::inference::two_sided_t(t, df),
        }
    }

    /// The F test of `L beta = 0` (pbkrtest's `KRmodcomp`: scaled Wald statistic on the
    /// adjusted covariance) and the F before the scaling (`FtestU`).
    pub(crate) fn f_test(&self, fit: &LmmFit, l: &DMatrix<f64>) -> (FTest, f64) {
        let q = l.clone().svd(false, false).rank(1e-9 * l.amax().max(1.0)) as f64;
        let lb = l * &fit.beta;
        let wald = (l * &self.phi_a * l.transpose())
            .try_inverse()
            .map_or(f64::NAN, |inv| lb.dot(&(inv * &lb)));
        let (den_df, scaling) = self
            .df_and_scaling(&fit.vcov, l, q)
            .unwrap_or((f64::NAN, f64::NAN));
        let f = scaling * wald / q;
        let test = FTest {
            f,
            num_df: q,
            den_df,
            p: crate::inference::f_upper(f, q, den_df),
        };
        (test, wald / q)
    }
}
