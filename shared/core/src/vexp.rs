//! The exponential and the reductions of the predictor's per-goal loops, written so the compiler
//! vectorises them: no calls, no branches, only arithmetic, comparisons and bit operations that SSE2
//! (the x86-64 baseline) has in every lane. `f64::exp` is a call into libm, one goal at a time.
//!
//! [`exp`]: Cody–Waite range reduction `x = n ln 2 + r`, `|r| ≤ ln 2 / 2`, then the Taylor series of
//! `e^r` to degree 13 (truncation below 0.02 ulp), scaled by `2^n` built in the exponent bits. Within
//! 2 ulp of the correctly rounded value (tested against `f64::exp`); 0 below `MIN_ARG` (where the
//! result would be subnormal), ∞ above `MAX_ARG`, NaN for NaN.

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

/// `out[i] = e^(xs[i] − shift)`, and their sum (summed in four lanes, then together). Two loops: a
/// plain one the compiler vectorises whole, then the sum.
#[inline]
pub fn exp_shifted_sum(xs: &[f64], shift: f64, out: &mut [f64]) -> f64 {
    for (o, &x) in out.iter_mut().zip(xs) {
        *o = exp(x - shift);
    }
    sum(&out[..xs.len().min(out.len())])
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
