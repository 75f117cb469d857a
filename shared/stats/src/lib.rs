//! # hrc-stats: the statistics of hrc's studies
//!
//! Pure functions on slices, each checked in tests against printed tables or closed forms, and in
//! the workspace's tests against libraries we did not write (statsmodels, SciPy).
//!
//! | item | what |
//! |---|---|
//! | [`rm_anova`], [`paired_t`], [`interval`] | the within-subjects study: one-way repeated-measures ANOVA (the paper's test) with the Greenhouse–Geisser correction, post-hoc paired t-tests with a Bonferroni correction and intervals adjusted to match, 95 % intervals |
//! | [`rank`] | for measures that are mostly zero: the Friedman test, Wilcoxon's signed-rank test, Cochran's Q |
//! | [`reliability`] | Cronbach's α over a questionnaire's items |
//! | [`mixed`] | the linear mixed model with a random intercept per group, fitted by REML (the paper's H3) |
//! | [`f_sf`], [`t_two_sided`], [`normal_two_sided`], [`chi2_sf`] | the F, t, normal and χ² distributions, from the regularised incomplete beta and gamma functions |

pub mod mixed;
pub mod rank;
pub mod reliability;

use serde::Serialize;

/// Mean and sample standard deviation (n − 1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MeanSd {
    pub mean: f64,
    pub sd: f64,
}

/// A mean with its two-sided 95 % confidence interval (Student's t, `n − 1` degrees of freedom);
/// the half-width is 0 for a single value, NaN for none.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Interval {
    pub mean: f64,
    pub half_width: f64,
    pub n: usize,
}

pub fn interval(xs: &[f64]) -> Interval {
    let MeanSd { mean, sd } = mean_sd(xs);
    let n = xs.len();
    let half_width = match n {
        0 => f64::NAN,
        1 => 0.0,
        _ => t_critical_975((n - 1) as f64) * sd / (n as f64).sqrt(),
    };
    Interval {
        mean,
        half_width,
        n,
    }
}

/// The t with a two-sided p of 0.05 at `df` degrees of freedom.
pub fn t_critical_975(df: f64) -> f64 {
    t_critical(0.05, df)
}

/// The t with a two-sided p of `alpha` at `df` degrees of freedom, by bisection on the
/// distribution.
pub fn t_critical(alpha: f64, df: f64) -> f64 {
    bisect_two_sided(alpha, |t| t_two_sided(t, df))
}

/// The z with a two-sided p of `alpha`.
pub fn z_critical(alpha: f64) -> f64 {
    bisect_two_sided(alpha, normal_two_sided)
}

/// The x ≥ 0 where a decreasing two-sided p, `p(x)`, is `alpha`.
fn bisect_two_sided(alpha: f64, p: impl Fn(f64) -> f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 1e4);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if p(mid) > alpha {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

pub fn mean_sd(xs: &[f64]) -> MeanSd {
    let n = xs.len() as f64;
    if xs.is_empty() {
        return MeanSd {
            mean: f64::NAN,
            sd: f64::NAN,
        };
    }
    let mean = xs.iter().sum::<f64>() / n;
    let sd = if xs.len() > 1 {
        (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    MeanSd { mean, sd }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Anova {
    pub f: f64,
    pub df_conditions: f64,
    pub df_error: f64,
    /// p assuming sphericity (the paper's).
    pub p: f64,
    /// The Greenhouse–Geisser ε: how far the conditions' differences are from sphericity, from
    /// 1 / (k − 1) (as far as can be) to 1 (spherical).
    pub epsilon_gg: f64,
    /// p with both degrees of freedom multiplied by ε: the one to read.
    pub p_gg: f64,
}

/// One-way repeated-measures ANOVA. `data[c][s]` is condition `c`, subject `s` (all conditions the
/// same subjects). `None` when the error variance is zero (e.g. every value equal) or too few data.
pub fn rm_anova(data: &[Vec<f64>]) -> Option<Anova> {
    let k = data.len();
    let n = data.first()?.len();
    if k < 2 || n < 2 || data.iter().any(|c| c.len() != n) {
        return None;
    }
    let grand = data.iter().flatten().sum::<f64>() / (k * n) as f64;
    let cond_means: Vec<f64> = data
        .iter()
        .map(|c| c.iter().sum::<f64>() / n as f64)
        .collect();
    let subj_means: Vec<f64> = (0..n)
        .map(|s| data.iter().map(|c| c[s]).sum::<f64>() / k as f64)
        .collect();
    let ss_total: f64 = data.iter().flatten().map(|x| (x - grand).powi(2)).sum();
    let ss_cond: f64 = n as f64 * cond_means.iter().map(|m| (m - grand).powi(2)).sum::<f64>();
    let ss_subj: f64 = k as f64 * subj_means.iter().map(|m| (m - grand).powi(2)).sum::<f64>();
    let ss_err = (ss_total - ss_cond - ss_subj).max(0.0);
    let df_c = (k - 1) as f64;
    let df_e = ((k - 1) * (n - 1)) as f64;
    if ss_err <= 1e-12 * ss_total.max(1e-300) || ss_total == 0.0 {
        return None;
    }
    let f = (ss_cond / df_c) / (ss_err / df_e);
    let epsilon_gg = greenhouse_geisser(data);
    Some(Anova {
        f,
        df_conditions: df_c,
        df_error: df_e,
        p: f_sf(f, df_c, df_e),
        epsilon_gg,
        p_gg: f_sf(f, epsilon_gg * df_c, epsilon_gg * df_e),
    })
}

/// The Greenhouse–Geisser ε of `data[c][s]`: with `S` the conditions' covariance over subjects and
/// `D` it double-centred (which is `S` seen through orthonormal contrasts),
/// `ε = tr(D)² / ((k − 1) · tr(D²))`, clamped to its range [1 / (k − 1), 1].
fn greenhouse_geisser(data: &[Vec<f64>]) -> f64 {
    let k = data.len();
    let n = data[0].len() as f64;
    let means: Vec<f64> = data.iter().map(|c| c.iter().sum::<f64>() / n).collect();
    let cov = |i: usize, j: usize| {
        data[i]
            .iter()
            .zip(&data[j])
            .map(|(x, y)| (x - means[i]) * (y - means[j]))
            .sum::<f64>()
            / (n - 1.0)
    };
    let s: Vec<Vec<f64>> = (0..k)
        .map(|i| (0..k).map(|j| cov(i, j)).collect())
        .collect();
    let row: Vec<f64> = s.iter().map(|r| r.iter().sum::<f64>() / k as f64).collect();
    let all = row.iter().sum::<f64>() / k as f64;
    let (mut trace, mut square) = (0.0, 0.0);
    for i in 0..k {
        for j in 0..k {
            let d = s[i][j] - row[i] - row[j] + all;
            square += d * d;
            if i == j {
                trace += d;
            }
        }
    }
    let lowest = 1.0 / (k - 1) as f64;
    if square <= 0.0 {
        return 1.0;
    }
    (trace * trace / ((k - 1) as f64 * square)).clamp(lowest, 1.0)
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PairedT {
    pub t: f64,
    pub df: f64,
    /// Two-sided p, uncorrected.
    pub p: f64,
    /// Two-sided p times the number of comparisons, capped at 1.
    pub p_bonferroni: f64,
    /// `mean(a − b)`.
    pub mean_difference: f64,
    /// The confidence of each interval below, `1 − 0.05 / comparisons`, so that all of them hold
    /// together with 95 % (Bonferroni), as the corrected p does.
    pub confidence: f64,
    /// The interval of `mean(a − b)` at that confidence (Student's t).
    pub ci: [f64; 2],
    /// The paired effect size, Cohen's `d_z = mean(a − b) / sd(a − b)`.
    pub d_z: f64,
    /// Its interval at that confidence, from the large-sample normal approximation
    /// `SE(d_z) = √(1/n + d_z²/2n)`.
    pub d_z_ci: [f64; 2],
}

/// Paired t-test of `a − b`, Bonferroni-corrected for `comparisons`, with the paired effect size
/// and intervals adjusted to match. `None` if the differences have no variance.
pub fn paired_t(a: &[f64], b: &[f64], comparisons: usize) -> Option<PairedT> {
    if a.len() != b.len() || a.len() < 2 {
        return None;
    }
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let MeanSd { mean, sd } = mean_sd(&d);
    if sd <= 1e-12 * mean.abs().max(1e-300) || sd == 0.0 {
        return None;
    }
    let n = d.len() as f64;
    let t = mean / (sd / n.sqrt());
    let df = n - 1.0;
    let p = t_two_sided(t, df);
    let d_z = mean / sd;
    let se = (1.0 / n + d_z * d_z / (2.0 * n)).sqrt();
    let alpha = 0.05 / comparisons.max(1) as f64;
    let (t_crit, z_crit) = (t_critical(alpha, df), z_critical(alpha));
    let half = t_crit * sd / n.sqrt();
    Some(PairedT {
        t,
        df,
        p,
        p_bonferroni: (p * comparisons.max(1) as f64).min(1.0),
        mean_difference: mean,
        confidence: 1.0 - alpha,
        ci: [mean - half, mean + half],
        d_z,
        d_z_ci: [d_z - z_crit * se, d_z + z_crit * se],
    })
}

/// Survival function of the F distribution: P(F > f).
pub fn f_sf(f: f64, d1: f64, d2: f64) -> f64 {
    if f <= 0.0 {
        return 1.0;
    }
    reg_inc_beta(d2 / 2.0, d1 / 2.0, d2 / (d2 + d1 * f))
}

/// Survival function of the χ² distribution with `df` degrees of freedom: P(X > x).
pub fn chi2_sf(x: f64, df: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    gamma_q(df / 2.0, x / 2.0)
}

/// Two-sided p of Student's t.
pub fn t_two_sided(t: f64, df: f64) -> f64 {
    reg_inc_beta(df / 2.0, 0.5, df / (df + t * t))
}

/// Two-sided p of a standard normal z: `P(|Z| > |z|) = Q(1/2, z²/2)`, the regularised upper
/// incomplete gamma function, accurate to about 1e-15 (a rational approximation of erfc is not).
pub fn normal_two_sided(z: f64) -> f64 {
    if z.is_nan() {
        return f64::NAN;
    }
    gamma_q(0.5, 0.5 * z * z)
}

/// The regularised upper incomplete gamma function `Q(a, x) = Γ(a, x) / Γ(a)`, by its series
/// below `a + 1` and Lentz's continued fraction above.
pub fn gamma_q(a: f64, x: f64) -> f64 {
    const EPS: f64 = 1e-16;
    if x <= 0.0 {
        return 1.0;
    }
    let front = (-x + a * x.ln() - ln_gamma(a)).exp();
    if x < a + 1.0 {
        let (mut term, mut sum, mut n) = (1.0 / a, 1.0 / a, a);
        for _ in 0..10_000 {
            n += 1.0;
            term *= x / n;
            sum += term;
            if term.abs() < sum.abs() * EPS {
                break;
            }
        }
        return (1.0 - sum * front).max(0.0);
    }
    let mut b = x + 1.0 - a;
    let mut c = 1.0 / TINY;
    let mut d = 1.0 / b;
    let mut h = d;
    for i in 1..10_000 {
        let an = -(i as f64) * (i as f64 - a);
        b += 2.0;
        d = an * d + b;
        d = away_from_zero(d);
        c = b + an / c;
        c = away_from_zero(c);
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < EPS {
            break;
        }
    }
    front * h
}

/// How close to 0 a denominator of Lentz's method may come before it is moved away.
const TINY: f64 = 1e-300;

/// `x`, or [`TINY`] if `x` is closer to 0 than that (Lentz's guard against dividing by zero).
fn away_from_zero(x: f64) -> f64 {
    if x.abs() < TINY { TINY } else { x }
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7, n = 9).
pub fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection.
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let sum = C[1..]
        .iter()
        .enumerate()
        .fold(C[0], |acc, (i, c)| acc + c / (x + i as f64 + 1.0));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// The regularised incomplete beta function I_x(a, b).
pub fn reg_inc_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    if x < (a + 1.0) / (a + b + 2.0) {
        ln_front.exp() * beta_cf(a, b, x) / a
    } else {
        1.0 - ln_front.exp() * beta_cf(b, a, 1.0 - x) / b
    }
}

/// The continued fraction of the incomplete beta function, by the modified Lentz method.
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    const EPS: f64 = 1e-15;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    d = 1.0 / away_from_zero(d);
    let mut h = d;
    for m in 1..=500 {
        let m = f64::from(m);
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + aa * d;
        d = away_from_zero(d);
        c = 1.0 + aa / c;
        c = away_from_zero(c);
        d = 1.0 / d;
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + aa * d;
        d = away_from_zero(d);
        c = 1.0 + aa / c;
        c = away_from_zero(c);
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < EPS {
            break;
        }
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The standard normal's 97.5th percentile.
    const Z_975: f64 = 1.959_963_984_540_054;

    /// Against printed tables: t(0.975) is 12.706 at 1 df, 2.262 at 9, 1.960 in the limit.
    #[test]
    fn the_95_percent_interval_uses_students_t() {
        for (df, t) in [(1.0, 12.706), (9.0, 2.262), (27.0, 2.052), (1e6, 1.960)] {
            assert!((t_critical_975(df) - t).abs() < 1e-3, "df {df}");
        }
        let i = interval(&[1.0, 2.0, 3.0]);
        assert_eq!(i.mean, 2.0);
        assert!((i.half_width - 4.303 / 3f64.sqrt()).abs() < 1e-3);
        assert_eq!(interval(&[5.0]).half_width, 0.0);
    }

    #[test]
    fn f_distribution_reproduces_the_papers_reported_p_values() {
        // (F, df1, df2, p) as printed in §IV-E of the paper.
        for (f, d1, d2, p) in [
            (3.364, 2.0, 40.0, 0.045),
            (1.405, 2.0, 40.0, 0.257),
            (2.259, 2.0, 50.0, 0.115),
            (4.887, 2.0, 50.0, 0.012),
            (3.809, 2.0, 50.0, 0.029),
            (3.258, 2.0, 50.0, 0.047),
        ] {
            let got = f_sf(f, d1, d2);
            assert!(
                (got - p).abs() < 0.0015,
                "F({d1},{d2}) = {f}: p {got} vs paper {p}"
            );
        }
        assert!(f_sf(79.653, 2.0, 50.0) < 0.005);
    }

    #[test]
    fn t_distribution_known_values() {
        // Critical values: t(10) = 2.228 at p = 0.05, t(27) = 2.052 at 0.05, t(5) = 4.032 at 0.01.
        assert!((t_two_sided(2.228, 10.0) - 0.05).abs() < 2e-4);
        assert!((t_two_sided(2.052, 27.0) - 0.05).abs() < 2e-4);
        assert!((t_two_sided(4.032, 5.0) - 0.01).abs() < 2e-4);
        assert!((t_two_sided(0.0, 8.0) - 1.0).abs() < 1e-12);
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-12);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-12);
    }

    #[test]
    fn normal_and_chi_square_known_values() {
        // P(|Z| > 1.959964) = 0.05, P(|Z| > 2.575829) = 0.01, P(|Z| > 0) = 1; Q(1, x) = e^-x.
        assert!((normal_two_sided(Z_975) - 0.05).abs() < 1e-12);
        assert!((normal_two_sided(-2.575_829_303_549) - 0.01).abs() < 1e-11);
        assert_eq!(normal_two_sided(0.0), 1.0);
        assert!(normal_two_sided(40.0) < 1e-300);
        for x in [0.1, 1.0, 2.5, 10.0] {
            assert!((gamma_q(1.0, x) - (-x).exp()).abs() < 1e-14, "{x}");
            // χ² with 2 df is the exponential of mean 2.
            assert!((chi2_sf(x, 2.0) - (-x / 2.0).exp()).abs() < 1e-14, "{x}");
        }
        assert!((chi2_sf(5.991_464_547, 2.0) - 0.05).abs() < 1e-9);
    }

    #[test]
    fn rm_anova_by_hand() {
        // Three subjects, three conditions; computed by hand: grand mean 5, condition means 4, 5, 6,
        // subject means 4, 16/3, 17/3. SS_cond = 3·(1+0+1) = 6, SS_subj = 3·(1 + 1/9 + 4/9) = 14/3,
        // SS_total = 12, SS_err = 4/3, F = (6/2)/((4/3)/4) = 9.
        let data = vec![
            vec![3.0, 4.0, 5.0],
            vec![4.0, 6.0, 5.0],
            vec![5.0, 6.0, 7.0],
        ];
        let a = rm_anova(&data).unwrap();
        assert!((a.f - 9.0).abs() < 1e-12, "{a:?}");
        assert_eq!((a.df_conditions, a.df_error), (2.0, 4.0));
        // F(2, 4) survival has the closed form (1 + F/2)^-2.
        assert!((a.p - (1.0f64 + 4.5).powi(-2)).abs() < 1e-12, "{}", a.p);
        assert!(rm_anova(&[vec![0.0; 5], vec![0.0; 5], vec![0.0; 5]]).is_none());
    }

    #[test]
    fn greenhouse_geisser_is_one_when_spherical_and_falls_when_not() {
        // Compound symmetry (every pair of conditions equally correlated) is spherical: ε = 1.
        let base = [1.0, 4.0, 2.0, 8.0, 5.0, 7.0];
        let data: Vec<Vec<f64>> = (0..3)
            .map(|c| base.iter().map(|b| b + c as f64).collect())
            .collect();
        let mut noisy = data.clone();
        for (s, x) in noisy[2].iter_mut().enumerate() {
            *x += if s % 2 == 0 { 0.5 } else { -0.5 };
        }
        let a = rm_anova(&noisy).unwrap();
        assert!(a.epsilon_gg > 0.5 && a.epsilon_gg <= 1.0, "{a:?}");
        // All the error in one condition's differences: far from spherical, ε near its floor
        // 1/2, and the corrected p larger.
        let mut lopsided = data;
        for (s, x) in lopsided[2].iter_mut().enumerate() {
            *x += 3.0 * s as f64;
        }
        let b = rm_anova(&lopsided).unwrap();
        assert!(b.epsilon_gg < 0.6 && b.epsilon_gg >= 0.5, "{b:?}");
        assert!(b.p_gg > b.p, "{b:?}");
    }

    #[test]
    fn paired_t_by_hand_and_bonferroni() {
        // Differences 1, 2, 3: mean 2, sd 1, t = 2/(1/√3) = 2√3.
        let r = paired_t(&[2.0, 4.0, 6.0], &[1.0, 2.0, 3.0], 3).unwrap();
        assert!((r.t - 2.0 * 3f64.sqrt()).abs() < 1e-12);
        assert!((r.p_bonferroni - (3.0 * r.p).min(1.0)).abs() < 1e-15);
        // d_z = 2 / 1; SE = √(1/3 + 4/6) = 1. One comparison: the plain 95 % intervals.
        let one = paired_t(&[2.0, 4.0, 6.0], &[1.0, 2.0, 3.0], 1).unwrap();
        assert!((one.d_z - 2.0).abs() < 1e-12);
        assert!((one.d_z_ci[0] - (2.0 - Z_975)).abs() < 1e-9);
        assert!((one.d_z_ci[1] - (2.0 + Z_975)).abs() < 1e-9);
        // The mean difference's: 2 ± t(0.975, 2) · 1/√3 = 2 ± 4.303/√3.
        assert!(
            (one.ci[1] - 2.0 - 4.302_653 / 3f64.sqrt()).abs() < 1e-5,
            "{one:?}"
        );
        // Three comparisons: each interval at 98.33 %, wider (z 2.394, t(2) 7.649 from tables).
        assert!((r.confidence - (1.0 - 0.05 / 3.0)).abs() < 1e-15);
        assert!((r.d_z_ci[1] - 2.0 - 2.393_98).abs() < 1e-4, "{r:?}");
        assert!((r.ci[1] - 2.0 - 7.6488 / 3f64.sqrt()).abs() < 1e-3, "{r:?}");
        assert!(paired_t(&[1.0, 2.0], &[1.0, 2.0], 3).is_none());
        let ms = mean_sd(&[1.0, 2.0, 3.0, 4.0]);
        assert!((ms.mean - 2.5).abs() < 1e-15 && (ms.sd - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
    }
}
