//! The exponential of every value of a slice, in a loop the compiler vectorizes.
//!
//! A kernel matrix is one exponential per entry, and the C library's `exp` is a call per value
//! that no loop can vectorize: measured on this project's machines, the exponentials were about
//! half of a 1,000 × 1,000 correlation matrix and of a suggestion's posterior
//! (docs/performance.md). Here each value is reduced to `x = n ln 2 + r` with `|r| ≤ ½ ln 2`
//! (Cody and Waite's two-part `ln 2`, so `n ln 2` is exact), `eʳ` is its Taylor polynomial of
//! degree 13 (truncation below 2⁻⁵⁶ relative on that interval) and `2ⁿ` is built from its bits.
//! The result is within 2 ulp of the C library's `eˣ` (tested).
//!
//! Arguments below −708 (where `eˣ` is below 2⁻¹⁰²¹ and leaves the normal numbers) give 0; a kernel
//! correlation that small is 0 to every use. The arithmetic is the same on every path (no fused
//! multiply-add), so the AVX2 loop and the portable one give bit-identical results.

/// `2⁵² + 2⁵¹`: adding it to a number of magnitude below `2⁵¹` rounds that number to an integer,
/// which then sits in the low bits of the sum's mantissa.
const SHIFT: f64 = 6_755_399_441_055_744.0;
const LOG2_E: f64 = std::f64::consts::LOG2_E;
/// `ln 2` in two parts: the high part has 32 trailing zero bits, so `n · LN2_HI` is exact.
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// Below this the result would leave the normal numbers.
const LOWEST: f64 = -708.0;

/// `1/k!` for `k = 0, 1, …, 13`.
const TAYLOR: [f64; 14] = {
    let mut c = [1.0; 14];
    let mut k = 1;
    while k < 14 {
        c[k] = c[k - 1] / k as f64;
        k += 1;
    }
    c
};

/// `eˣ` for `x ≤ 0` (a larger `x` is taken as 0). Inlined into the loops below.
#[inline(always)]
fn exp_nonpositive(x: f64) -> f64 {
    // `clamp` keeps a NaN a NaN.
    let clamped = x.clamp(LOWEST, 0.0);
    let t = clamped * LOG2_E + SHIFT;
    let n = t - SHIFT;
    let r = (clamped - n * LN2_HI) - n * LN2_LO;
    // Estrin's scheme: four levels of independent products instead of Horner's chain of 13, so
    // that the loop is not bound by the latency of one long chain.
    let c = &TAYLOR;
    let (r2, r4) = (r * r, r * r * (r * r));
    let pair = |k: usize| c[k] + c[k + 1] * r;
    let low = (pair(0) + pair(2) * r2) + (pair(4) + pair(6) * r2) * r4;
    let high = (pair(8) + pair(10) * r2) + pair(12) * r4;
    let p = low + high * (r4 * r4);
    // The integer n is the difference of the bit patterns; 2ⁿ has exponent field n + 1023.
    let n_bits = t.to_bits().wrapping_sub(SHIFT.to_bits());
    let scale = f64::from_bits(n_bits.wrapping_add(1023) << 52);
    if x < LOWEST { 0.0 } else { p * scale }
}

/// `v ← eᵛ` for every value of `v`, each at most 0 (a positive value is taken as 0).
pub fn exp_nonpositive_in_place(v: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2 (checked above), the only feature the function enables.
        unsafe { exp_in_place_avx2(v) };
        return;
    }
    exp_in_place_portable(v);
}

#[inline(always)]
fn exp_in_place_portable(v: &mut [f64]) {
    for x in v {
        *x = exp_nonpositive(*x);
    }
}

/// The same loop compiled for AVX2: four values per instruction instead of SSE2's two.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn exp_in_place_avx2(v: &mut [f64]) {
    exp_in_place_portable(v);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn matches_the_c_library_within_two_ulp_over_the_normal_range() {
        let mut worst = 0;
        let mut xs: Vec<f64> = (0..200_001)
            .map(|i| LOWEST * (i as f64 / 200_000.0))
            .collect();
        // Near 0, where kernel values near 1 live, and around the reduction's breakpoints.
        xs.extend((0..10_000).map(|i| -(i as f64) * 1e-6));
        xs.extend((1..1020).map(|k| -(k as f64 + 0.5) * std::f64::consts::LN_2));
        let mut got = xs.clone();
        exp_nonpositive_in_place(&mut got);
        for (&x, &y) in xs.iter().zip(&got) {
            worst = worst.max(ulps(y, x.exp()));
        }
        assert!(worst <= 2, "worst error {worst} ulp");
    }

    #[test]
    fn zero_below_the_normal_range_and_one_at_zero() {
        let mut v = vec![
            0.0,
            -0.0,
            1.0,
            LOWEST - 1e-9,
            -745.0,
            -1e300,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        exp_nonpositive_in_place(&mut v);
        assert_eq!(v[..7], [1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
        assert!(v[7].is_nan());
    }

    #[test]
    fn the_portable_loop_and_the_dispatched_one_agree_bit_for_bit() {
        let xs: Vec<f64> = (0..4099).map(|i| -(i as f64 * 0.173).powi(2)).collect();
        let mut a = xs.clone();
        let mut b = xs;
        exp_nonpositive_in_place(&mut a);
        exp_in_place_portable(&mut b);
        assert_eq!(a, b);
    }
}
