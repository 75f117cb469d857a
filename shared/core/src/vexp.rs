//! The exponential, the distances and the reductions of the predictor's per-goal loops, written so
//! the compiler vectorises them: no calls, no branches, only arithmetic, comparisons and bit
//! operations that SSE2 (the x86-64 baseline) has in every lane. `f64::exp` is a call into libm, one
//! goal at a time. On a CPU with AVX2 (asked at run time) the same loops run four lanes wide; the
//! operations are the same, so are the bits.
//!
//! [`exp`]: Cody–Waite range reduction `x = n ln 2 + r`, `|r| ≤ ln 2 / 2`, then the Taylor series of
//! `e^r` to degree 13 (truncation below 0.02 ulp), scaled by `2^n` built in the exponent bits. Within
//! 2 ulp of the correctly rounded value (tested against `f64::exp`); 0 below `MIN_ARG` (just above
//! e^-708.4, where results become subnormal), ∞ above `MAX_ARG`, NaN for NaN.

/// Below this `exp` is 0: e^-708 ≈ 3e-308 is the smallest normal double's neighbourhood.
pub const MIN_ARG: f64 = -708.0;
/// Above this `exp` is ∞ (a little early: e^709.78 is the largest double; keeping `n` ≤ 1023 keeps
/// the scaling one multiplication).
pub const MAX_ARG: f64 = 709.0;

const LOG2E: f64 = std::f64::consts::LOG2_E;
// ln 2 split so that n · LN2_HI is exact for |n| < 2^11 (fdlibm's constants).
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// 1.5 · 2^52: adding it rounds to an integer held in the low mantissa bits.
const SHIFT: f64 = 6_755_399_441_055_744.0;

/// 1/k! for k = 13 down to 2, for Horner's scheme.
const INV_FACT: [f64; 12] = [
    1.0 / 6_227_020_800.0,
    1.0 / 479_001_600.0,
    1.0 / 39_916_800.0,
    1.0 / 3_628_800.0,
    1.0 / 362_880.0,
    1.0 / 40_320.0,
    1.0 / 5_040.0,
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    1.0 / 2.0,
];

/// e^x, branch-free (see the module's notes for its range and accuracy).
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    let xc = if x < MIN_ARG { MIN_ARG } else { x };
    let xc = if xc > MAX_ARG { MAX_ARG } else { xc };
    let t = xc * LOG2E + SHIFT;
    let n = t - SHIFT;
    let r = (xc - n * LN2_HI) - n * LN2_LO;
    let mut p = INV_FACT[0];
    for c in &INV_FACT[1..] {
        p = p * r + c;
    }
    let p = (p * r + 1.0) * r + 1.0;
    // 2^n: n + 1023 in the exponent field (n is in [-1022, 1023] here).
    let n_bits = t.to_bits().wrapping_sub(SHIFT.to_bits());
    let scale = f64::from_bits(n_bits.wrapping_add(1023) << 52);
    let y = p * scale;
    let y = if x < MIN_ARG { 0.0 } else { y };
    if x > MAX_ARG { f64::INFINITY } else { y }
}

/// The largest value of `xs` (−∞ for none); NaN-free input assumed (a NaN is skipped or kept,
/// depending on its lane). Four lanes: max is exact, so their order does not matter.
#[inline]
pub fn max(xs: &[f64]) -> f64 {
    let mut lanes = [f64::NEG_INFINITY; 4];
    let chunks = xs.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for (l, &x) in lanes.iter_mut().zip(c) {
            *l = if x > *l { x } else { *l };
        }
    }
    let mut m = lanes.into_iter().fold(f64::NEG_INFINITY, f64::max);
    for &x in rest {
        m = if x > m { x } else { m };
    }
    m
}

/// A public function that runs its body four lanes wide (AVX2) where the CPU has it, and as the
/// x86-64 baseline (SSE2) otherwise, plus the baseline one under a second name for the tests.
macro_rules! wide {
    ($(#[$m:meta])* pub fn $name:ident / $narrow:ident ($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block) => {
        $(#[$m])*
        #[inline]
        pub fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            fn four($($arg: $ty),*) $(-> $ret)? {
                $narrow($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            if avx2() {
                // SAFETY: the CPU has AVX2 (asked at run time just above).
                return unsafe { four($($arg),*) };
            }
            $narrow($($arg),*)
        }

        #[inline(always)]
        fn $narrow($($arg: $ty),*) $(-> $ret)? $body
    };
}

wide! {
    /// `out[i] = e^(xs[i] − shift)`, and their sum (in four lanes, then together): a plain loop the
    /// compiler vectorises whole, then the sum.
    pub fn exp_shifted_sum / exp_shifted_sum_narrow(xs: &[f64], shift: f64, out: &mut [f64]) -> f64 {
        for (o, &x) in out.iter_mut().zip(xs) {
            *o = exp(x - shift);
        }
        sum(&out[..xs.len().min(out.len())])
    }
}

wide! {
    /// `out[i] = |p − (x[i], y[i], z[i])|`.
    pub fn distances / distances_narrow(p: [f64; 3], x: &[f64], y: &[f64], z: &[f64], out: &mut [f64]) {
        for (((d, x), y), z) in out.iter_mut().zip(x).zip(y).zip(z) {
            let (dx, dy, dz) = (p[0] - x, p[1] - y, p[2] - z);
            *d = (dx * dx + dy * dy + dz * dz).sqrt();
        }
    }
}

wide! {
    /// The predictor's log-posterior `prior − β (path + d − start + κ away)` of every goal, and its
    /// largest value. `away` first gains `dt` wherever `d > radius` (the hand is away from the goal).
    pub fn log_posterior / log_posterior_narrow(
        out: &mut [f64],
        prior: &[f64],
        d: &[f64],
        start: &[f64],
        away: &mut [f64],
        k: Terms,
    ) -> f64 {
        let lanes = out.iter_mut().zip(prior).zip(d).zip(start).zip(away.iter_mut());
        for ((((lp, prior), &d), start), away) in lanes {
            *away += if d > k.radius { k.dt } else { 0.0 };
            let excess = k.path + d - start + k.kappa * *away;
            // With no effort prior, `x − 0·start` is `x` to the bit: the paper's belief.
            *lp = prior - k.beta * excess - k.effort * start;
        }
        max(out)
    }
}

wide! {
    /// `xs[i] *= by`.
    pub fn scale / scale_narrow(xs: &mut [f64], by: f64) {
        xs.iter_mut().for_each(|x| *x *= by);
    }
}

/// The scalars of [`log_posterior`].
#[derive(Clone, Copy, Debug)]
pub struct Terms {
    /// Seconds to add to `away` where the hand is away (0 to add none).
    pub dt: f64,
    /// Within this distance the hand is at a goal, m.
    pub radius: f64,
    /// The path travelled in the segment, m.
    pub path: f64,
    pub beta: f64,
    pub kappa: f64,
    /// β_p, the effort prior's weight on `start`.
    pub effort: f64,
}

/// Whether this CPU has AVX2, asked once. The wide and the narrow loops do the same IEEE operations
/// in the same order (no fused multiply-add), so their results are the same bits.
#[cfg(target_arch = "x86_64")]
#[inline]
fn avx2() -> bool {
    use std::sync::atomic::{AtomicU8, Ordering};
    static HAS: AtomicU8 = AtomicU8::new(0);
    match HAS.load(Ordering::Relaxed) {
        1 => false,
        2 => true,
        _ => {
            let has = std::is_x86_feature_detected!("avx2");
            HAS.store(if has { 2 } else { 1 }, Ordering::Relaxed);
            has
        }
    }
}

/// The sum of `xs`, in four lanes added together at the end.
#[inline]
pub fn sum(xs: &[f64]) -> f64 {
    let mut lanes = [0.0; 4];
    let chunks = xs.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for (l, x) in lanes.iter_mut().zip(c) {
            *l += x;
        }
    }
    rest.iter()
        .fold((lanes[0] + lanes[1]) + (lanes[2] + lanes[3]), |s, x| s + x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn ulps(a: f64, b: f64) -> u64 {
        a.to_bits().abs_diff(b.to_bits())
    }

    #[test]
    fn within_two_ulp_of_libm_over_the_whole_range() {
        let mut rng = Rng::new(11);
        let mut worst = 0;
        for k in 0..200_000 {
            let x = match k % 3 {
                0 => rng.range(MIN_ARG, MAX_ARG - 0.01),
                1 => rng.range(-40.0, 1.0),
                _ => rng.range(-1.0, 1.0) * 1e-6,
            };
            let (got, want) = (exp(x), x.exp());
            worst = worst.max(ulps(got, want));
            assert!(ulps(got, want) <= 2, "exp({x}) = {got}, libm {want}");
        }
        assert!(
            worst >= 1,
            "the kernel is not libm, so it differs somewhere"
        );
        for x in [0.0, -0.0, 1.0, -1.0, std::f64::consts::LN_2, -700.0, 700.0] {
            assert!(ulps(exp(x), x.exp()) <= 2, "{x}");
        }
        assert_eq!(exp(0.0), 1.0);
    }

    #[test]
    fn the_wide_and_narrow_loops_give_the_same_bits() {
        let mut rng = Rng::new(9);
        let n = 1031;
        let xs: Vec<f64> = (0..n).map(|_| rng.range(-800.0, 3.0)).collect();
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        let sa = exp_shifted_sum(&xs, 1.5, &mut a);
        let sb = exp_shifted_sum_narrow(&xs, 1.5, &mut b);
        assert_eq!((sa.to_bits(), &a), (sb.to_bits(), &b));
        let g: Vec<Vec<f64>> = (0..3)
            .map(|_| (0..n).map(|_| rng.range(-1.0, 1.0)).collect())
            .collect();
        distances([0.1, 0.2, 0.3], &g[0], &g[1], &g[2], &mut a);
        distances_narrow([0.1, 0.2, 0.3], &g[0], &g[1], &g[2], &mut b);
        assert_eq!(a, b);
        let k = Terms {
            dt: 0.01,
            radius: 0.5,
            path: 0.3,
            beta: 25.0,
            kappa: 1.0,
            effort: 3.0,
        };
        let (mut away_a, mut away_b) = (g[1].clone(), g[1].clone());
        let (mut la, mut lb) = (vec![0.0; n], vec![0.0; n]);
        let ma = log_posterior(&mut la, &g[0], &a, &g[2], &mut away_a, k);
        let mb = log_posterior_narrow(&mut lb, &g[0], &b, &g[2], &mut away_b, k);
        assert_eq!((ma.to_bits(), &la, &away_a), (mb.to_bits(), &lb, &away_b));
    }

    #[test]
    fn ln2_is_split_exactly() {
        assert_eq!(LN2_HI + LN2_LO, std::f64::consts::LN_2);
        assert_eq!(
            LN2_HI.to_bits() & 0x1f_ffff,
            0,
            "the high part has 21 zero low bits"
        );
    }

    #[test]
    fn the_edges_are_zero_infinity_and_nan() {
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(-709.0), 0.0);
        assert_eq!(exp(-1e300), 0.0);
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert_eq!(exp(710.0), f64::INFINITY);
        assert!(exp(f64::NAN).is_nan());
        assert!(exp(MIN_ARG) > 0.0 && exp(MIN_ARG).is_normal());
        assert!(exp(MAX_ARG).is_finite());
    }

    #[test]
    fn the_reductions_agree_with_the_plain_loops() {
        let mut rng = Rng::new(5);
        for n in [0, 1, 3, 4, 5, 17, 1024] {
            let xs: Vec<f64> = (0..n).map(|_| rng.range(-30.0, 5.0)).collect();
            let m = max(&xs);
            assert_eq!(m, xs.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            let mut out = vec![0.0; n];
            let sum = exp_shifted_sum(&xs, m, &mut out);
            let plain: f64 = xs.iter().map(|x| (x - m).exp()).sum();
            assert!(
                (sum - plain).abs() <= 1e-14 * plain.max(1.0),
                "{sum} vs {plain}"
            );
            for (o, x) in out.iter().zip(&xs) {
                assert!(ulps(*o, (x - m).exp()) <= 2);
            }
        }
    }
}
