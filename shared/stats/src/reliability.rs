//! Internal consistency: Cronbach's α.

/// Cronbach's α of `rows`, each one respondent's answers to the same `k` items (already
/// reverse-coded where an item asks in the negative):
///
/// `α = k / (k − 1) · (1 − Σ var(item) / var(total))`, sample variances (n − 1).
///
/// `None` with fewer than two items or two rows, rows of different lengths, or a total with no
/// variance (every respondent's sum equal).
pub fn cronbach_alpha(rows: &[Vec<f64>]) -> Option<f64> {
    let k = rows.first()?.len();
    let n = rows.len();
    if k < 2 || n < 2 || rows.iter().any(|r| r.len() != k) {
        return None;
    }
    let var = |xs: &mut dyn Iterator<Item = f64>| {
        let xs: Vec<f64> = xs.collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64
    };
    let items: f64 = (0..k).map(|j| var(&mut rows.iter().map(|r| r[j]))).sum();
    let total = var(&mut rows.iter().map(|r| r.iter().sum()));
    if total <= 0.0 {
        return None;
    }
    Some(k as f64 / (k - 1) as f64 * (1.0 - items / total))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alpha_by_hand() {
        // Items (1, 2, 3) and (1, 3, 2): variances 1 and 1; totals 2, 5, 5, variance 3.
        // α = 2 · (1 − 2/3) = 2/3.
        let rows = vec![vec![1.0, 1.0], vec![2.0, 3.0], vec![3.0, 2.0]];
        assert!((cronbach_alpha(&rows).unwrap() - 2.0 / 3.0).abs() < 1e-15);
        // Perfectly parallel items: α = 1.
        let rows = vec![
            vec![1.0, 1.0, 1.0],
            vec![4.0, 4.0, 4.0],
            vec![2.0, 2.0, 2.0],
        ];
        assert!((cronbach_alpha(&rows).unwrap() - 1.0).abs() < 1e-15);
        assert!(cronbach_alpha(&[vec![1.0, 2.0]]).is_none());
        assert!(cronbach_alpha(&[vec![1.0, 2.0], vec![2.0, 1.0]]).is_none());
    }
}
