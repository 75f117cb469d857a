//! Tests on ranks, for measures that are mostly zero with a long tail (collision and contact time,
//! idle time), where an ANOVA's normal errors do not hold: the Friedman test over the conditions,
//! Wilcoxon's signed-rank test for a pair, and Cochran's Q for a yes/no per trial (any collision).
//! Each follows the definition SciPy and statsmodels use, so that a test can hold them to it.

use crate::{chi2_sf, normal_two_sided};
use serde::Serialize;

/// The Friedman test of `k` related conditions.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Friedman {
    /// χ², corrected for ties.
    pub chi2: f64,
    pub df: f64,
    pub p: f64,
}

/// The Friedman test; `data[c][s]` is condition `c`, subject `s`. Each subject's values are ranked
/// (ties take the mean rank), `χ² = 12 / (n k (k + 1)) · Σ R_c² − 3 n (k + 1)` over the conditions'
/// rank sums `R_c`, divided by `1 − Σ (t³ − t) / (n k (k² − 1))` for the ties. `None` with fewer
/// than 2 conditions or subjects, or when every subject's values are all tied (nothing to rank).
pub fn friedman(data: &[Vec<f64>]) -> Option<Friedman> {
    let k = data.len();
    let n = data.first()?.len();
    if k < 2
        || n < 2
        || data
            .iter()
            .any(|c| c.len() != n || c.iter().any(|x| !x.is_finite()))
    {
        return None;
    }
    let mut sums = vec![0.0; k];
    let mut ties = 0.0;
    for s in 0..n {
        let row: Vec<f64> = data.iter().map(|c| c[s]).collect();
        let (ranks, t) = ranks(&row);
        ties += t;
        for (sum, r) in sums.iter_mut().zip(ranks) {
            *sum += r;
        }
    }
    let (nf, kf) = (n as f64, k as f64);
    let correction = 1.0 - ties / (nf * kf * (kf * kf - 1.0));
    if correction <= 1e-12 {
        return None;
    }
    let chi2 = (12.0 / (nf * kf * (kf + 1.0)) * sums.iter().map(|r| r * r).sum::<f64>()
        - 3.0 * nf * (kf + 1.0))
        / correction;
    let df = kf - 1.0;
    Some(Friedman {
        chi2,
        df,
        p: chi2_sf(chi2, df),
    })
}

/// How a [`Wilcoxon`] test's p was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WilcoxonMethod {
    /// The exact distribution of the rank sum: no tied differences, at most [`EXACT_UP_TO`].
    Exact,
    /// The normal approximation, with the variance corrected for ties and no continuity
    /// correction.
    Normal,
}

/// The largest number of non-zero differences the exact distribution is used for.
pub const EXACT_UP_TO: usize = 50;

/// Wilcoxon's signed-rank test of `a − b`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Wilcoxon {
    /// The smaller of the positive and the negative differences' rank sums.
    pub w: f64,
    /// The positive differences' rank sum: below its null mean `n (n + 1) / 4`, `a` tends lower.
    pub w_plus: f64,
    /// Differences that are not zero: zeros are dropped before ranking (Wilcoxon's own rule).
    pub n: usize,
    pub method: WilcoxonMethod,
    /// The normal approximation's z, for the [`WilcoxonMethod::Normal`] method.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub z: Option<f64>,
    /// Two-sided p, uncorrected.
    pub p: f64,
    /// Two-sided p times the number of comparisons, capped at 1.
    pub p_bonferroni: f64,
}

/// Wilcoxon's signed-rank test of `a − b`, two-sided, Bonferroni-corrected for `comparisons`.
/// `None` when the lengths differ, a value is not finite, or no difference is non-zero.
pub fn wilcoxon(a: &[f64], b: &[f64], comparisons: usize) -> Option<Wilcoxon> {
    if a.len() != b.len() || a.iter().chain(b).any(|x| !x.is_finite()) {
        return None;
    }
    // A difference within rounding of the values themselves is a zero.
    let d: Vec<f64> = a
        .iter()
        .zip(b)
        .map(|(x, y)| x - y)
        .zip(a.iter().zip(b))
        .filter(|(d, (x, y))| d.abs() > 1e-12 * x.abs().max(y.abs()))
        .map(|(d, _)| d)
        .collect();
    let n = d.len();
    if n == 0 {
        return None;
    }
    let size: Vec<f64> = d.iter().map(|x| x.abs()).collect();
    let (ranks, ties) = ranks(&size);
    let plus: f64 = d
        .iter()
        .zip(&ranks)
        .filter(|(x, _)| **x > 0.0)
        .map(|(_, r)| r)
        .sum();
    let nf = n as f64;
    let total = nf * (nf + 1.0) / 2.0;
    let w = plus.min(total - plus);
    let (method, z, p) = if ties == 0.0 && n <= EXACT_UP_TO {
        // `w` is a whole number without ties.
        (
            WilcoxonMethod::Exact,
            None,
            (2.0 * exact_cdf(n, w.round() as usize)).min(1.0),
        )
    } else {
        let var = nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0 - ties / 48.0;
        if var <= 0.0 {
            return None;
        }
        let z = (w - total / 2.0) / var.sqrt();
        (WilcoxonMethod::Normal, Some(z), normal_two_sided(z))
    };
    Some(Wilcoxon {
        w,
        w_plus: plus,
        n,
        method,
        z,
        p,
        p_bonferroni: (p * comparisons.max(1) as f64).min(1.0),
    })
}

impl Wilcoxon {
    /// Whether `a` tends lower than `b`: the positive differences' ranks sum below their null mean.
    pub fn a_lower(&self) -> bool {
        let n = self.n as f64;
        self.w_plus < n * (n + 1.0) / 4.0
    }
}

/// P(W⁺ ≤ w) for `n` untied differences under the null: the share of the 2ⁿ sign patterns whose
/// positive ranks sum to at most `w`, counted by dynamic programming over the ranks.
fn exact_cdf(n: usize, w: usize) -> f64 {
    let max = n * (n + 1) / 2;
    let mut ways = vec![0.0f64; max + 1];
    ways[0] = 1.0;
    for rank in 1..=n {
        for s in (rank..=max).rev() {
            ways[s] += ways[s - rank];
        }
    }
    let below: f64 = ways[..=w.min(max)].iter().sum();
    below / 2f64.powi(n as i32)
}

/// Cochran's Q test of `k` related yes/no conditions.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CochranQ {
    pub q: f64,
    pub df: f64,
    pub p: f64,
    /// The share of yes in each condition, in `data`'s order.
    pub proportions: [f64; 3],
}

/// Cochran's Q; `data[c][s]` is condition `c`, subject `s` (three conditions, as the study has).
/// `Q = (k − 1) (k Σ C_c² − N²) / (k N − Σ R_s²)` over the conditions' totals `C_c`, the subjects'
/// `R_s` and the grand total `N`, against χ² with `k − 1` degrees of freedom. `None` when no subject
/// differs between conditions (every row all yes or all no).
pub fn cochran_q(data: &[Vec<bool>; 3]) -> Option<CochranQ> {
    let n = data[0].len();
    if n < 2 || data.iter().any(|c| c.len() != n) {
        return None;
    }
    let k = 3.0;
    let cols: Vec<f64> = data
        .iter()
        .map(|c| c.iter().filter(|&&x| x).count() as f64)
        .collect();
    let rows: Vec<f64> = (0..n)
        .map(|s| data.iter().filter(|c| c[s]).count() as f64)
        .collect();
    let total: f64 = cols.iter().sum();
    let denominator = k * total - rows.iter().map(|r| r * r).sum::<f64>();
    if denominator <= 0.0 {
        return None;
    }
    let q = (k - 1.0) * (k * cols.iter().map(|c| c * c).sum::<f64>() - total * total) / denominator;
    Some(CochranQ {
        q,
        df: k - 1.0,
        p: chi2_sf(q, k - 1.0),
        proportions: [0, 1, 2].map(|c| cols[c] / n as f64),
    })
}

/// `x` to 12 significant digits: values that are equal but for rounding (0.06 − 0.04 and
/// 0.04 − 0.02, or a time summed from ticks) rank as the ties they are.
fn significant(x: f64) -> f64 {
    // Below 1e-290 the scale would overflow; such values are as good as 0 and rank as they are.
    if x.abs() < 1e-290 || !x.is_finite() {
        return x;
    }
    let scale = 10f64.powi(11 - x.abs().log10().floor() as i32);
    (x * scale).round() / scale
}

/// The ranks of `xs` from 1, ties (to 12 significant digits) taking their mean rank, and
/// `Σ (t³ − t)` over the groups of `t` tied values.
fn ranks(xs: &[f64]) -> (Vec<f64>, f64) {
    let xs: Vec<f64> = xs.iter().copied().map(significant).collect();
    let mut order: Vec<usize> = (0..xs.len()).collect();
    order.sort_by(|&i, &j| xs[i].total_cmp(&xs[j]));
    let mut ranks = vec![0.0; xs.len()];
    let mut ties = 0.0;
    let mut i = 0;
    while i < order.len() {
        let mut j = i + 1;
        while j < order.len() && xs[order[j]] == xs[order[i]] {
            j += 1;
        }
        let mean = (i + j + 1) as f64 / 2.0;
        for &o in &order[i..j] {
            ranks[o] = mean;
        }
        let t = (j - i) as f64;
        ties += t * t * t - t;
        i = j;
    }
    (ranks, ties)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranks_share_ties() {
        let (r, t) = ranks(&[3.0, 1.0, 3.0, 2.0]);
        assert_eq!(r, vec![3.5, 1.0, 3.5, 2.0]);
        assert_eq!(t, 6.0);
        // Equal but for floating-point rounding.
        assert_ne!(0.06 - 0.04, 0.04 - 0.02);
        let (r, t) = ranks(&[0.06 - 0.04, 0.04 - 0.02, 1e-3]);
        assert_eq!((r, t), (vec![2.5, 2.5, 1.0], 6.0));
    }

    /// By hand: four subjects ranking three conditions the same way give R = 4, 8, 12 and
    /// χ² = 12/(4·3·4)·(16 + 64 + 144) − 3·4·4 = 8, p = e^−4 (χ² with 2 df).
    #[test]
    fn friedman_by_hand() {
        let data = vec![vec![1.0; 4], vec![2.0; 4], vec![3.0, 3.0, 3.0, 4.0]];
        let f = friedman(&data).unwrap();
        assert!((f.chi2 - 8.0).abs() < 1e-12, "{f:?}");
        assert!((f.p - (-4.0f64).exp()).abs() < 1e-12);
        // Every row tied: nothing to rank.
        assert!(friedman(&[vec![0.0; 5], vec![0.0; 5], vec![0.0; 5]]).is_none());
    }

    /// The exact distribution against its counts: with n = 3 the 8 sign patterns give W⁺ = 0, 1,
    /// 2, 3, 3, 4, 5, 6, so P(W⁺ ≤ 1) = 2/8; every difference one sign gives p = 2/2ⁿ.
    #[test]
    fn wilcoxon_exact_and_normal() {
        assert_eq!(exact_cdf(3, 1), 0.25);
        assert_eq!(exact_cdf(3, 6), 1.0);
        let a = [1.5, 2.5, 3.5, 4.5, 5.5, 6.5];
        let w = wilcoxon(&a, &[0.0; 6], 3).unwrap();
        assert_eq!(w.method, WilcoxonMethod::Exact);
        assert_eq!(w.w, 0.0);
        assert!((w.p - 2.0 / 64.0).abs() < 1e-15 && (w.p_bonferroni - 6.0 / 64.0).abs() < 1e-15);
        // Zeros are dropped; ties take the normal approximation.
        let w = wilcoxon(&[0.0, 1.0, 1.0, 2.0, -1.0], &[0.0; 5], 1).unwrap();
        assert_eq!((w.n, w.method), (4, WilcoxonMethod::Normal));
        // Ranks 2, 2, 4 positive, 2 negative: W = 2; var = 4·5·9/24 − (27 − 3)/48 = 7.
        assert_eq!(w.w, 2.0);
        assert!(
            (w.z.unwrap() - (2.0 - 5.0) / 7f64.sqrt()).abs() < 1e-12,
            "{w:?}"
        );
        assert!(wilcoxon(&[1.0, 2.0], &[1.0, 2.0], 1).is_none());
        assert!(wilcoxon(&[f64::NAN, 2.0], &[1.0, 1.0], 1).is_none());
        // The mean says a is higher (one large difference), the ranks that it is lower.
        let w = wilcoxon(&[10.0, 0.0, 0.0, 0.0, 0.0], &[0.0, 1.0, 1.0, 1.0, 1.0], 1).unwrap();
        assert_eq!((w.w_plus, w.w), (5.0, 5.0));
        assert!(w.a_lower());
    }

    /// By hand: C = 3, 1, 0 of 4 subjects; R = 1, 1, 1, 1; N = 4:
    /// Q = 2 · (3 · 10 − 16) / (3 · 4 − 4) = 3.5.
    #[test]
    fn cochran_q_by_hand() {
        let data = [
            vec![true, true, true, false],
            vec![false, false, false, true],
            vec![false; 4],
        ];
        let q = cochran_q(&data).unwrap();
        assert!((q.q - 3.5).abs() < 1e-12, "{q:?}");
        assert_eq!(q.proportions, [0.75, 0.25, 0.0]);
        assert!(cochran_q(&[vec![false; 4], vec![false; 4], vec![false; 4]]).is_none());
    }
}
