//! The linear mixed model with one random intercept per group, fitted by restricted maximum
//! likelihood: `y = Xβ + u[group] + ε`, `u ~ N(0, σ²ψ)`, `ε ~ N(0, σ²)`.
//!
//! Within a group of `m` observations the covariance is `σ²V`, `V = I + ψ11ᵀ`, whose inverse and
//! determinant have closed forms (`V⁻¹ = I − ψ/(1 + mψ)·11ᵀ`, `|V| = 1 + mψ`). So the REML
//! log-likelihood, with `β` at its GLS estimate and `σ²` profiled out, is a function of `ψ` alone,
//!
//! `ℓ(ψ) = −½ Σ ln(1 + m_g ψ) − ½ (n − p) ln(rᵀV⁻¹r) − ½ ln |XᵀV⁻¹X|`,
//!
//! maximised here over `ψ ≥ 0` by a grid on `ln ψ`, then bisection on its derivative. The fixed effects'
//! standard errors come from the inverse of the observed Hessian of `ℓ(β, ψ)` in `(β, ψ)` together,
//! cross terms included: the covariance statsmodels' `MixedLM` reports, so its `bse_fe`, its
//! z-test p-values, `cov_re` (`σ²ψ`) and `scale` (`σ²`) are what [`Fit`] holds.

use crate::normal_two_sided;
use nalgebra::{DMatrix, DVector};

/// One fixed effect.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Coef {
    pub estimate: f64,
    pub se: f64,
    pub z: f64,
    /// Two-sided, from the normal distribution (as statsmodels' `MixedLM`).
    pub p: f64,
}

/// A fitted model.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Fit {
    /// In the design matrix's column order.
    pub fixed: Vec<Coef>,
    /// The random intercept's variance, `σ²ψ`.
    pub group_variance: f64,
    /// The residual variance, `σ²`.
    pub residual_variance: f64,
    pub n_obs: usize,
    pub n_groups: usize,
    /// The groups' variance sits on its bound (0): the model is the ordinary linear one, and the
    /// standard errors treat `ψ` as free.
    pub at_boundary: bool,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MixedError {
    #[error("{rows} rows of the design, {y} outcomes and {groups} group labels: they must agree")]
    Shape {
        rows: usize,
        y: usize,
        groups: usize,
    },
    #[error(
        "{n} observations cannot fit {p} fixed effects and a variance by REML: it needs more observations than fixed effects"
    )]
    TooFew { n: usize, p: usize },
    #[error("{0} groups: a random intercept needs at least two")]
    TooFewGroups(usize),
    #[error(
        "every group has one observation: the groups' variance cannot be told from the residual's"
    )]
    OneEach,
    #[error("the design's columns are linearly dependent: a fixed effect is not estimable")]
    Singular,
    #[error(
        "the likelihood's curvature at its maximum is not that of a maximum (a variance of a fixed effect is not positive): no standard errors"
    )]
    NotDefinite,
    #[error("an outcome or a design value is not finite")]
    NotFinite,
    #[error(
        "the residuals have no variance: the fixed effects and one shift per group fit every outcome exactly"
    )]
    NoResidual,
}

/// The sufficient statistics of one group.
struct Group {
    m: f64,
    rows: Vec<usize>,
    /// `Xᵢᵀ1`.
    sx: DVector<f64>,
}

struct Problem<'a> {
    y: &'a DVector<f64>,
    x: &'a DMatrix<f64>,
    groups: Vec<Group>,
    xtx: DMatrix<f64>,
    fac: f64,
}

/// What `ψ` gives: the GLS estimate, its normal matrix and the weighted residual sum.
struct AtPsi {
    beta: DVector<f64>,
    xtvix: DMatrix<f64>,
    resid: DVector<f64>,
    rvir: f64,
    objective: f64,
}

impl Problem<'_> {
    fn at(&self, psi: f64) -> Option<AtPsi> {
        let c = |g: &Group| psi / (1.0 + psi * g.m);
        let mut xtvix = self.xtx.clone();
        let mut xtviy = self.x.tr_mul(self.y);
        for g in &self.groups {
            let sy: f64 = g.rows.iter().map(|&i| self.y[i]).sum();
            xtvix -= c(g) * &g.sx * g.sx.transpose();
            xtviy -= c(g) * sy * &g.sx;
        }
        let chol = xtvix.clone().cholesky()?;
        let beta = chol.solve(&xtviy);
        let resid = self.y - self.x * &beta;
        let rvir: f64 = self
            .groups
            .iter()
            .map(|g| {
                let (s, ss) = g.rows.iter().fold((0.0, 0.0), |(s, ss), &i| {
                    (s + resid[i], ss + resid[i] * resid[i])
                });
                ss - c(g) * s * s
            })
            .sum();
        if rvir.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let logdet_m: f64 = chol.l().diagonal().iter().map(|d| 2.0 * d.ln()).sum();
        let logdet_v: f64 = self.groups.iter().map(|g| (1.0 + psi * g.m).ln()).sum();
        let objective = -0.5 * logdet_v - 0.5 * self.fac * rvir.ln() - 0.5 * logdet_m;
        Some(AtPsi {
            beta,
            xtvix,
            resid,
            rvir,
            objective,
        })
    }

    /// `dℓ/dψ` with `β` at its GLS estimate (which makes `∂ℓ/∂β` zero):
    /// `−½ Σ m/(1 + mψ) + ½ (n − p) B / rᵀV⁻¹r + ½ tr(M⁻¹A)`, with
    /// `B = Σ (1ᵀV⁻¹r)²` and `A = Σ XᵢᵀV⁻¹11ᵀV⁻¹Xᵢ`.
    fn score(&self, psi: f64) -> Option<f64> {
        let at = self.at(psi)?;
        let p = self.x.ncols();
        let minv = at.xtvix.clone().try_inverse()?;
        let (mut b, mut am, mut a_mat) = (0.0, 0.0, DMatrix::zeros(p, p));
        for g in &self.groups {
            let a = 1.0 / (1.0 + psi * g.m);
            let sr: f64 = g.rows.iter().map(|&i| at.resid[i]).sum();
            b += a * a * sr * sr;
            am += a * g.m;
            a_mat += a * a * &g.sx * g.sx.transpose();
        }
        Some(-0.5 * am + 0.5 * self.fac * b / at.rvir + 0.5 * (&minv * &a_mat).trace())
    }

    /// The observed Hessian of `ℓ(β, ψ)` at `β` = GLS(ψ), in `(β, ψ)`.
    fn hessian(&self, psi: f64, at: &AtPsi) -> Option<DMatrix<f64>> {
        let p = self.x.ncols();
        let fac = self.fac;
        let minv = at.xtvix.clone().try_inverse()?;
        let (mut cross, mut a_mat, mut f_mat) = (
            DVector::zeros(p),
            DMatrix::zeros(p, p),
            DMatrix::zeros(p, p),
        );
        let (mut b, mut d, mut tr_vj) = (0.0, 0.0, 0.0);
        for g in &self.groups {
            // V⁻¹1 = a·1.
            let a = 1.0 / (1.0 + psi * g.m);
            let sr: f64 = g.rows.iter().map(|&i| at.resid[i]).sum();
            cross += a * a * sr * &g.sx;
            b += a * a * sr * sr;
            d += 2.0 * a * a * a * g.m * sr * sr;
            tr_vj += (a * g.m).powi(2);
            let ss = &g.sx * g.sx.transpose();
            a_mat += a * a * &ss;
            f_mat += 2.0 * a * a * a * g.m * ss;
        }
        let rvir = at.rvir;
        let q = &minv * &a_mat;
        let reml = 0.5 * ((&q * &q).trace() - (&minv * &f_mat).trace());
        let h_psi = 0.5 * tr_vj - 0.5 * fac * (d / rvir - b * b / (rvir * rvir)) + reml;
        let mut h = DMatrix::zeros(p + 1, p + 1);
        h.view_mut((0, 0), (p, p))
            .copy_from(&(-fac / rvir * &at.xtvix));
        let cross = -fac / rvir * cross;
        h.view_mut((p, 0), (1, p)).copy_from(&cross.transpose());
        h.view_mut((0, p), (p, 1)).copy_from(&cross);
        h[(p, p)] = h_psi;
        Some(h)
    }
}

/// Fit `y ~ X + (1 | group)` by REML. `x` is the design (`n × p`, the intercept a column of ones if
/// wanted); `groups[i]` any label of observation `i`'s group.
pub fn random_intercept_reml<G: Ord + Clone>(
    y: &[f64],
    x: &DMatrix<f64>,
    groups: &[G],
) -> Result<Fit, MixedError> {
    let (n, p) = x.shape();
    if y.len() != n || groups.len() != n {
        return Err(MixedError::Shape {
            rows: n,
            y: y.len(),
            groups: groups.len(),
        });
    }
    if y.iter().chain(x.iter()).any(|v| !v.is_finite()) {
        return Err(MixedError::NotFinite);
    }
    if n <= p {
        return Err(MixedError::TooFew { n, p });
    }
    let mut labels: Vec<&G> = groups.iter().collect();
    labels.sort();
    labels.dedup();
    if labels.len() < 2 {
        return Err(MixedError::TooFewGroups(labels.len()));
    }
    let groups_: Vec<Group> = labels
        .iter()
        .map(|label| {
            let rows: Vec<usize> = (0..n).filter(|&i| &groups[i] == *label).collect();
            let sx = rows
                .iter()
                .fold(DVector::zeros(p), |acc, &i| acc + x.row(i).transpose());
            Group {
                m: rows.len() as f64,
                rows,
                sx,
            }
        })
        .collect();
    if groups_.iter().all(|g| g.rows.len() < 2) {
        return Err(MixedError::OneEach);
    }
    let y = DVector::from_column_slice(y);
    let xtx = x.tr_mul(x);
    if xtx.clone().cholesky().is_none() || x.clone().rank(1e-10 * x.norm().max(1.0)) < p {
        return Err(MixedError::Singular);
    }
    let problem = Problem {
        y: &y,
        x,
        groups: groups_,
        xtx,
        fac: (n - p) as f64,
    };
    let psi = maximise(&problem).ok_or(MixedError::NoResidual)?;
    let at = problem.at(psi).ok_or(MixedError::NoResidual)?;
    let h = problem.hessian(psi, &at).ok_or(MixedError::Singular)?;
    let cov = (-h).try_inverse().ok_or(MixedError::Singular)?;
    if (0..p).any(|j| cov[(j, j)].partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)) {
        return Err(MixedError::NotDefinite);
    }
    let fixed = (0..p)
        .map(|j| {
            let se = cov[(j, j)].sqrt();
            let z = at.beta[j] / se;
            Coef {
                estimate: at.beta[j],
                se,
                z,
                p: normal_two_sided(z),
            }
        })
        .collect();
    let scale = at.rvir / problem.fac;
    // Residuals that vanish against the outcome's own spread: the fixed effects and one shift per
    // group fit every outcome exactly, and the variances are not estimable.
    let mean = y.mean();
    let spread = y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
    if scale <= 1e-12 * spread.max(f64::MIN_POSITIVE) {
        return Err(MixedError::NoResidual);
    }
    Ok(Fit {
        fixed,
        group_variance: psi * scale,
        residual_variance: scale,
        n_obs: n,
        n_groups: labels.len(),
        at_boundary: psi == 0.0,
    })
}

/// The `ψ ≥ 0` of the largest REML log-likelihood: the best of a grid on `ln ψ` (and `ψ = 0`),
/// then the root of its derivative between the best point's neighbours.
fn maximise(problem: &Problem) -> Option<f64> {
    let f = |t: f64| {
        problem
            .at(t.exp())
            .map_or(f64::NEG_INFINITY, |a| a.objective)
    };
    const LO: f64 = -25.0;
    const HI: f64 = 14.0;
    const STEP: f64 = 0.25;
    let grid: Vec<f64> = (0..)
        .map(|i| LO + STEP * i as f64)
        .take_while(|t| *t <= HI)
        .collect();
    let values: Vec<f64> = grid.iter().map(|&t| f(t)).collect();
    let (best, &top) = values
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))?;
    let at_zero = problem.at(0.0)?.objective;
    if !top.is_finite() && !at_zero.is_finite() {
        return None;
    }
    // The likelihood still rising towards ψ → 0: the bound.
    if best == 0 || at_zero >= top {
        return Some(0.0);
    }
    // Still rising as ψ → ∞: the residual variance goes to 0 (an exact fit within groups).
    if best == grid.len() - 1 {
        return None;
    }
    // The likelihood is largest between the best point's neighbours: where its derivative in ψ
    // changes sign. A root is found to the last bits, where a search on values alone stops at
    // about √ε.
    let (mut a, mut b) = (grid[best - 1], grid[(best + 1).min(grid.len() - 1)]);
    let rising = |t: f64| problem.score(t.exp()).is_some_and(|s| s > 0.0);
    if !rising(a) || rising(b) {
        return Some(grid[best].exp());
    }
    for _ in 0..200 {
        let mid = 0.5 * (a + b);
        if mid <= a || mid >= b {
            break;
        }
        if rising(mid) {
            a = mid;
        } else {
            b = mid;
        }
    }
    Some((0.5 * (a + b)).exp())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A balanced one-way layout with a random intercept has the ANOVA estimators as its REML
    /// solution (when positive): σ² = MS_within, σ²ψ = (MS_between − MS_within) / m, and the
    /// intercept's variance (MS_between / (g·m)).
    #[test]
    fn balanced_one_way_reml_is_the_anova_estimator() {
        let data = [
            [4.1, 5.0, 4.6],
            [6.2, 6.9, 7.4],
            [3.0, 2.2, 3.1],
            [5.5, 4.9, 6.1],
        ];
        let (g, m) = (data.len() as f64, 3.0);
        let y: Vec<f64> = data.iter().flatten().copied().collect();
        let groups: Vec<usize> = (0..y.len()).map(|i| i / 3).collect();
        let x = DMatrix::from_element(y.len(), 1, 1.0);
        let fit = random_intercept_reml(&y, &x, &groups).unwrap();
        let grand = y.iter().sum::<f64>() / y.len() as f64;
        let means: Vec<f64> = data.iter().map(|r| r.iter().sum::<f64>() / m).collect();
        let msb = m * means.iter().map(|u| (u - grand).powi(2)).sum::<f64>() / (g - 1.0);
        let msw = data
            .iter()
            .zip(&means)
            .map(|(r, u)| r.iter().map(|v| (v - u).powi(2)).sum::<f64>())
            .sum::<f64>()
            / (g * (m - 1.0));
        assert!((fit.residual_variance - msw).abs() < 1e-7, "{fit:?} {msw}");
        assert!(
            (fit.group_variance - (msb - msw) / m).abs() < 1e-7,
            "{fit:?} {}",
            (msb - msw) / m
        );
        assert!((fit.fixed[0].estimate - grand).abs() < 1e-12);
        assert!((fit.fixed[0].se - (msb / (g * m)).sqrt()).abs() < 1e-6);
        assert!(!fit.at_boundary);
    }

    #[test]
    fn groups_that_do_not_differ_put_the_variance_at_zero() {
        // The group means are equal: MS_between = 0 < MS_within.
        let y = [1.0, 3.0, 3.0, 1.0, 2.0, 2.0];
        let groups = [0, 0, 1, 1, 2, 2];
        let x = DMatrix::from_element(6, 1, 1.0);
        let fit = random_intercept_reml(&y, &x, &groups).unwrap();
        assert!(fit.at_boundary && fit.group_variance == 0.0, "{fit:?}");
        assert!((fit.residual_variance - 4.0 / 5.0).abs() < 1e-12);
    }

    #[test]
    fn an_exact_fit_is_refused_not_given_a_zero_variance() {
        // Group 1 is group 0 plus 2, at every level of x: nothing is left for the residual.
        let y = [1.0, 2.0, 4.0, 3.0, 4.0, 6.0];
        let groups = [0, 0, 0, 1, 1, 1];
        let x = DMatrix::from_row_slice(
            6,
            2,
            &[1.0, 0.0, 1.0, 1.0, 1.0, 3.0, 1.0, 0.0, 1.0, 1.0, 1.0, 3.0],
        );
        assert_eq!(
            random_intercept_reml(&y, &x, &groups),
            Err(MixedError::NoResidual)
        );
    }

    #[test]
    fn bad_designs_are_refused_with_their_reason() {
        let x = DMatrix::from_row_slice(4, 2, &[1.0, 2.0, 1.0, 2.0, 1.0, 2.0, 1.0, 2.0]);
        let fit = random_intercept_reml(&[1.0, 2.0, 3.0, 4.0], &x, &[0, 0, 1, 1]);
        assert_eq!(fit, Err(MixedError::Singular));
        let x = DMatrix::from_element(2, 1, 1.0);
        assert_eq!(
            random_intercept_reml(&[1.0, 2.0], &x, &[0, 0]),
            Err(MixedError::TooFewGroups(1))
        );
        assert!(matches!(
            random_intercept_reml(&[1.0, f64::NAN], &x, &[0, 1]),
            Err(MixedError::NotFinite)
        ));
        assert!(matches!(
            random_intercept_reml(&[1.0], &x, &[0, 1]),
            Err(MixedError::Shape { .. })
        ));
    }
}
