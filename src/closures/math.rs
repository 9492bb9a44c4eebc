//! `exp` and `ln` of `N` lanes at once, for the closures' transcendental
//! terms (Beetstra's two powers of `Re`, Gunn's `Re^0.2`).
//!
//! ## Why not libm (choice, documented)
//! The closures of a gas step run once per particle, and glibc's `exp`,
//! `log` and `pow` are scalar calls: on the riser bench (50,000 beads) they
//! took about 7 % of the coupling's time, more than half of the closures
//! pass. These versions are straight-line code over `[f64; N]` that the
//! compiler turns into vector instructions, so four particles share each
//! instruction. They use only `+ - * /`, comparisons and bit operations,
//! each rounded by IEEE 754 (Rust never fuses a multiply-add on its own),
//! so their results are the same on every x86-64 machine and libm version
//! (glibc picks its `exp` and `pow` at run time by CPU).
//!
//! Accuracy, tested below against the standard library over the whole
//! range (400,000 arguments each): within 1 ulp of it for `exp` and `ln`
//! of normal results, subnormal `exp` results within 2 units of the
//! subnormal spacing. The special values are those of IEEE 754: `exp(NaN)`
//! and `ln(x < 0)` are NaN, `exp(-inf) = 0`, `ln(0) = -inf`,
//! `ln(inf) = inf`.
//!
//! ## Method
//! `exp(x)`: `k = round(x / ln 2)` (by adding and removing `1.5 * 2^52`),
//! `r = x - k ln 2` with `ln 2` split in a high part whose products with `k`
//! are exact and a low part (Cody and Waite's reduction), so
//! `|r| <= ln 2 / 2`; `e^r` by its Taylor series to `r^13 / 13!`
//! (truncation below `5e-18` relative there), in Estrin's form; the result
//! scaled by `2^k` built in the exponent bits (in two halves, so that
//! subnormal results come out too).
//!
//! `ln(x)`: `x = m 2^e` with `m` in `[sqrt(1/2), sqrt(2))`, `f = m - 1`
//! (exact), `s = f / (2 + f)`, so `ln m = 2 atanh(s) = 2s + s R(s^2)` with
//! `R(z) = sum_k 2 z^k / (2k + 1)` to `k = 10` (`|s| < 0.172`: truncation
//! below `1e-18` relative). Since `2s = f - s f`, `2s = f - hf + s hf`
//! with `hf = f^2 / 2`, and `ln m = f - (hf - s (hf + R))`: the exact `f`
//! carries the result and the rest is a small correction. Then
//! `ln x = e ln 2 + ln m`, `ln 2` split as in `exp`.

/// `ln 2`'s high part: its first 32 significant bits, so that `k * LN2_HI`
/// is exact for `|k| < 2^21`.
const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
/// `ln 2 - LN2_HI`, rounded.
const LN2_LO: f64 = 1.9082149292705877e-10;
/// `1 / ln 2`.
const LOG2_E: f64 = std::f64::consts::LOG2_E;
/// `1.5 * 2^52`: added to a value of magnitude below `2^51`, it leaves the
/// value rounded to an integer in the low bits of the sum.
const ROUND: f64 = 6755399441055744.0;
/// Largest `x` with a finite `exp(x)`.
const EXP_MAX: f64 = 709.782712893384;
/// Below this `exp(x)` rounds to zero.
const EXP_MIN: f64 = -745.1332191019412;

/// `c[0] + c[1] z + ... + c[K-1] z^(K-1)` by Estrin's scheme: pairs
/// `c[2i] + c[2i+1] z`, then pairs of those with `z^2`, and so on. (Choice:
/// Horner's rule is one chain of `K - 1` dependent multiply-adds, which
/// made the closures wait on their latency: about 100 cycles per `exp`;
/// Estrin's depth is `log2 K` levels.)
#[inline(always)]
fn estrin<const K: usize>(z: f64, c: [f64; K]) -> f64 {
    let mut v = c;
    let (mut n, mut p) = (K, z);
    while n > 1 {
        let m = n.div_ceil(2);
        for i in 0..m {
            v[i] = if 2 * i + 1 < n { v[2 * i] + v[2 * i + 1] * p } else { v[2 * i] };
        }
        n = m;
        p *= p;
    }
    v[0]
}

/// `e^x` of each lane.
#[inline(always)]
pub fn exp_n<const N: usize>(x: [f64; N]) -> [f64; N] {
    let mut out = [0.0; N];
    for l in 0..N {
        // Clamped so that k stays within the two-halves scaling; the
        // out-of-range lanes are selected at the end.
        let xc = x[l].clamp(EXP_MIN - 1.0, EXP_MAX + 1.0);
        let t = xc * LOG2_E + ROUND;
        let k = t - ROUND;
        let ki = (t.to_bits() as i64).wrapping_sub(ROUND.to_bits() as i64);
        let r = (xc - k * LN2_HI) - k * LN2_LO;
        // Taylor coefficients 1/n!, n = 2 to 13.
        let p = estrin(
            r,
            [
                0.5,
                1.0 / 6.0,
                1.0 / 24.0,
                1.0 / 120.0,
                1.0 / 720.0,
                1.0 / 5040.0,
                1.0 / 40320.0,
                1.0 / 362880.0,
                1.0 / 3628800.0,
                1.0 / 39916800.0,
                1.0 / 479001600.0,
                1.0 / 6227020800.0,
            ],
        );
        // 1 + r + r^2 p, the small terms summed first.
        let e = 1.0 + (r + r * r * p);
        let k1 = ki >> 1;
        let k2 = ki - k1;
        let s1 = f64::from_bits((k1.wrapping_add(1023) as u64) << 52);
        let s2 = f64::from_bits((k2.wrapping_add(1023) as u64) << 52);
        let y = e * s1 * s2;
        let y = if x[l] > EXP_MAX { f64::INFINITY } else { y };
        let y = if x[l] < EXP_MIN { 0.0 } else { y };
        out[l] = if x[l].is_nan() { x[l] } else { y };
    }
    out
}

/// `ln x` of each lane.
///
/// The special cases are selected by the bits, in an order that LLVM
/// vectorises (three float comparisons of `x` it merged into one class
/// test that it did not vectorise, and AVX2 has no vector `i64` to `f64`
/// conversion nor unsigned 64-bit comparison: `llvm-objdump` of the
/// `x86-64-v3` and native builds).
#[inline(always)]
pub fn ln_n<const N: usize>(x: [f64; N]) -> [f64; N] {
    const MANT: u64 = 0x000F_FFFF_FFFF_FFFF;
    const ONE: u64 = 0x3FF0_0000_0000_0000;
    const EXP: u64 = 0x7FF0_0000_0000_0000;
    // The mantissa bits of sqrt(2).
    const SQRT2_MANT: u64 = 0x0006_A09E_667F_3BCD;
    let mut out = [0.0; N];
    for l in 0..N {
        let v = x[l];
        let raw = v.to_bits();
        // Exponent bits zero: zero or subnormal, scaled into the normal
        // range first.
        let sub = raw & EXP == 0;
        let vs = if sub { v * 18014398509481984.0 } else { v };
        let b = vs.to_bits();
        // As i64 (both below 2^52).
        let big = (b & MANT) as i64 > SQRT2_MANT as i64;
        let e = ((b >> 52) & 0x7FF) as i64 - 1023 - if sub { 54 } else { 0 } + big as i64;
        let m = f64::from_bits(((b & MANT) | ONE) - if big { 1u64 << 52 } else { 0 });
        let f = m - 1.0;
        let s = f / (2.0 + f);
        let z = s * s;
        // R(z) = sum 2 z^k / (2k + 1), k = 1 to 10.
        let r = z * estrin(
            z,
            [
                2.0 / 3.0,
                2.0 / 5.0,
                2.0 / 7.0,
                2.0 / 9.0,
                2.0 / 11.0,
                2.0 / 13.0,
                2.0 / 15.0,
                2.0 / 17.0,
                2.0 / 19.0,
                2.0 / 21.0,
            ],
        );
        let hf = 0.5 * f * f;
        // `e as f64` through the rounding constant (exact for |e| < 2^51).
        let ef = f64::from_bits((ROUND.to_bits() as i64).wrapping_add(e) as u64) - ROUND;
        let y = ef * LN2_HI - ((hf - (s * (hf + r) + ef * LN2_LO)) - f);
        // Exponent bits all ones: inf or NaN, itself; then the sign bit
        // set: NaN; then +-0: -inf.
        let y = if (raw >> 52) & 0x7FF == 0x7FF { v } else { y };
        let y = if (raw as i64) < 0 { f64::NAN } else { y };
        out[l] = if v == 0.0 { f64::NEG_INFINITY } else { y };
    }
    out
}

/// `e^x`, [`exp_n`] of one lane.
#[inline]
pub fn exp(x: f64) -> f64 {
    exp_n([x])[0]
}

/// `ln x`, [`ln_n`] of one lane.
#[inline]
pub fn ln(x: f64) -> f64 {
    ln_n([x])[0]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// Distance in units in the last place (of the larger magnitude).
    fn ulps(a: f64, b: f64) -> f64 {
        if a == b {
            return 0.0;
        }
        let u = |v: f64| {
            let m = v.abs().max(f64::MIN_POSITIVE);
            f64::from_bits(m.to_bits() + 1) - m
        };
        (a - b).abs() / u(a).max(u(b))
    }

    #[test]
    fn exp_within_one_ulp_over_its_range() {
        let mut rng = Rng::new(7);
        let mut worst: f64 = 0.0;
        for i in 0..400_000 {
            // Uniform over the whole range, and dense near zero.
            let x = if i % 2 == 0 {
                EXP_MIN + (EXP_MAX - EXP_MIN) * rng.uniform()
            } else {
                (rng.uniform() - 0.5) * 4.0
            };
            let (got, want) = (exp(x), x.exp());
            let e = if want >= f64::MIN_POSITIVE {
                ulps(got, want)
            } else {
                // Subnormal results: in units of the subnormal spacing.
                (got - want).abs() / f64::from_bits(1)
            };
            assert!(e <= 1.0, "exp({x:e}) = {got:e}, std {want:e}: {e} ulp");
            worst = worst.max(e);
        }
        // Not all exact: the test would not see a broken comparison.
        assert!(worst > 0.0 && worst <= 1.0, "worst {worst} ulp");
    }

    #[test]
    fn exp_special_values() {
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-0.0), 1.0);
        assert!(ulps(exp(1.0), std::f64::consts::E) <= 1.0);
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(710.0), f64::INFINITY);
        assert_eq!(exp(-746.0), 0.0);
        assert!(exp(f64::NAN).is_nan());
        assert!(exp(EXP_MAX).is_finite());
        assert!(exp(EXP_MIN + 1e-3) > 0.0);
    }

    #[test]
    fn ln_within_one_ulp_over_its_range() {
        let mut rng = Rng::new(11);
        for i in 0..400_000 {
            // Log-uniform over the normal and subnormal numbers, and dense
            // near one (where ln is small).
            let x = match i % 3 {
                0 => (2.0f64).powf(-1074.0 + 2098.0 * rng.uniform()),
                1 => 1.0 + (rng.uniform() - 0.5) * 0.1,
                _ => rng.uniform() * 1e3,
            };
            let (got, want) = (ln(x), x.ln());
            let e = ulps(got, want);
            assert!(e <= 1.0, "ln({x:e}) = {got:e}, std {want:e}: {e} ulp");
        }
    }

    #[test]
    fn ln_special_values() {
        assert_eq!(ln(1.0), 0.0);
        assert!(ulps(ln(std::f64::consts::E), 1.0) <= 1.0);
        assert_eq!(ln(0.0), f64::NEG_INFINITY);
        assert_eq!(ln(-0.0), f64::NEG_INFINITY);
        assert_eq!(ln(f64::INFINITY), f64::INFINITY);
        assert!(ln(-1.0).is_nan());
        assert!(ln(f64::NEG_INFINITY).is_nan());
        assert!(ln(-f64::MIN_POSITIVE / 8.0).is_nan());
        assert!(ln(f64::NAN).is_nan());
        assert!((ln(f64::MIN_POSITIVE / 8.0) - (f64::MIN_POSITIVE / 8.0).ln()).abs() < 1e-12);
        assert_eq!(exp(ln(0.0)), 0.0);
    }

    #[test]
    fn lanes_match_one_lane() {
        let x = [0.3, -12.5, 700.0, 1e-300];
        let e = exp_n(x);
        let l = ln_n([0.3, 12.5, 700.0, 1e-300]);
        for i in 0..4 {
            assert_eq!(e[i].to_bits(), exp(x[i]).to_bits());
            assert_eq!(l[i].to_bits(), ln(x[i].abs()).to_bits());
        }
    }
}
