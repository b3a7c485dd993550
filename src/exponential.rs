//! `exp` without a libm call, for the RBF network's three exponentials per evaluation.

use crate::trig::ROUNDING_SHIFT;

/// Up to this `|x|` [`exp`] reduces `x` itself: `2^e` of the reduction is then a normal number.
const REDUCTION_LIMIT: f64 = 708.0;
/// `32/ln 2`.
const INV_LN2_32: f64 = 46.166_241_308_446_83;
/// `ln 2/32` in two parts: its leading 32 bits (`k` times it is exact for `|k| < 2²¹`), the rest.
const LN2_32_HIGH: f64 = 0.021_660_849_386_535_12;
const LN2_32_LOW: f64 = 5.963_171_653_970_586_6e-12;
/// `2^(j/32)` for `j = 0 … 31` as `t·(1 + c)`: `t` correctly rounded, `c` its relative
/// rounding error, which [`exp`] adds back to keep the rounded table out of its result.
const POWERS_OF_TWO: [(f64, f64); 32] = [
    (1.0, 0.0),
    (1.0218971486541166, 4.9997448722726326e-17),
    (1.0442737824274138, 8.189317638195515e-17),
    (1.0671404006768237, -7.402825309426177e-17),
    (1.0905077326652577, -2.7939114859515733e-17),
    (1.1143867425958924, 9.341710609905046e-17),
    (1.1387886347566916, 7.826573258636076e-17),
    (1.1637248587775775, 3.2904726646008416e-17),
    (1.189207115002721, 3.3484623336251524e-17),
    (1.215247359980469, -6.346552106729483e-17),
    (1.241857812073484, 3.750854201303127e-17),
    (1.2690509571917332, 2.1023049675215714e-18),
    (1.2968395546510096, 1.9572585293112036e-17),
    (1.3252366431597413, -2.1571477251208752e-17),
    (1.3542555469368927, 5.68648095791174e-17),
    (1.383909881963832, -4.8923067513522756e-17),
    (std::f64::consts::SQRT_2, -6.835808657661922e-17),
    (1.4451808069770467, -2.092304381843353e-17),
    (1.4768261459394993, -2.3591094770850053e-17),
    (1.5091644275934228, -6.735219232374683e-17),
    (1.5422108254079407, 5.1548301170786783e-17),
    (1.5759808451078865, -6.432131775424189e-18),
    (1.6104903319492543, 1.5341410053603723e-17),
    (1.645755478153965, -6.152602891550265e-17),
    (1.681792830507429, 4.875160526227062e-17),
    (1.718619298122478, -1.0772487078934056e-17),
    (1.7562521603732995, 1.685487290628973e-17),
    (1.7947090750031072, 1.01562190116415e-17),
    (1.8340080864093424, 1.790126907604513e-17),
    (1.8741676341103, -3.266924100901318e-17),
    (1.9152065613971474, -5.545065618639427e-17),
    (1.9571441241754002, 4.5784915277060095e-17),
];

/// `e^x` within an ulp of libm's: `x = (32e + j)·ln 2/32 + r` with `|r| ≤ ln 2/64`, so
/// `e^x = 2^e · 2^(j/32) · e^r`, the power from [`POWERS_OF_TWO`] and `e^r − 1` by its Taylor
/// series to `r⁶/6!` (the first term left out, `r⁷/7!`, is below 4·10⁻¹⁸); beyond
/// [`REDUCTION_LIMIT`] (and for a NaN) it is libm's.
// Inlined: libm's costs about twice as many instructions, and its call clobbers every
// floating-point register of the evaluation around it.
#[inline(always)]
pub(crate) fn exp(x: f64) -> f64 {
    // False for a NaN too, which libm's handles.
    if !reducible(x) {
        return libm_exp(x);
    }
    reduced_exp(x)
}

/// libm's `exp`, out of line: a call in the common path would make the registers live across
/// it spill there too.
#[cold]
#[inline(never)]
fn libm_exp(x: f64) -> f64 {
    x.exp()
}

/// [`exp`] of two arguments at once, each bit for bit what [`exp`] gives: the same arithmetic
/// in the two lanes of one SSE2 register (baseline on x86-64), about 25 instructions fewer
/// than two calls of [`exp`]; elsewhere the two calls.
#[inline(always)]
pub(crate) fn exp_pair([a, b]: [f64; 2]) -> [f64; 2] {
    if !(reducible(a) && reducible(b)) {
        return exp_each(a, b);
    }
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    {
        // SAFETY: the function only needs SSE2, which this build enables (the cfg checks it;
        // it is in every x86-64 target's baseline), and touches no memory through pointers.
        unsafe { reduced_exp_pair(a, b) }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    {
        [reduced_exp(a), reduced_exp(b)]
    }
}

/// [`exp`] of each, out of line as [`libm_exp`].
#[cold]
#[inline(never)]
fn exp_each(a: f64, b: f64) -> [f64; 2] {
    [exp(a), exp(b)]
}

/// [`reduced_exp`] lane by lane: every step is the same IEEE operation as there (packed
/// additions and products round as the scalar ones do), the table looked up per lane.
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
#[target_feature(enable = "sse2")]
#[inline]
fn reduced_exp_pair(a: f64, b: f64) -> [f64; 2] {
    use std::arch::x86_64::{
        _mm_add_epi64, _mm_add_pd, _mm_and_si128, _mm_castpd_si128, _mm_castsi128_pd,
        _mm_cvtsd_f64, _mm_cvtsi128_si64, _mm_mul_pd, _mm_set1_epi64x, _mm_set1_pd, _mm_set_pd,
        _mm_slli_epi64, _mm_sub_epi64, _mm_sub_pd, _mm_unpackhi_epi64, _mm_unpackhi_pd,
    };
    let c = _mm_set1_pd;
    let x = _mm_set_pd(b, a);
    let shift = c(ROUNDING_SHIFT);
    let shifted = _mm_add_pd(_mm_mul_pd(x, c(INV_LN2_32)), shift);
    let k = _mm_sub_pd(shifted, shift);
    let k_int = _mm_sub_epi64(_mm_castpd_si128(shifted), _mm_castpd_si128(shift));
    let r = _mm_sub_pd(
        _mm_sub_pd(x, _mm_mul_pd(k, c(LN2_32_HIGH))),
        _mm_mul_pd(k, c(LN2_32_LOW)),
    );
    let entry = |k: i64| POWERS_OF_TWO[(k & 31) as usize];
    let (power_a, correction_a) = entry(_mm_cvtsi128_si64(k_int));
    let (power_b, correction_b) = entry(_mm_cvtsi128_si64(_mm_unpackhi_epi64(k_int, k_int)));
    // (k >> 5) << 52 of the scalar version: bits 5.. of k moved to the exponent field.
    let exponent = _mm_and_si128(
        _mm_slli_epi64::<47>(k_int),
        _mm_set1_epi64x(0xfff0_0000_0000_0000_u64 as i64),
    );
    let power = _mm_castpd_si128(_mm_set_pd(power_b, power_a));
    let scale = _mm_castsi128_pd(_mm_add_epi64(power, exponent));
    let (add, mul) = (_mm_add_pd, _mm_mul_pd);
    let poly = add(c(1.0 / 120.0), mul(r, c(1.0 / 720.0)));
    let poly = add(c(1.0 / 24.0), mul(r, poly));
    let poly = add(c(1.0 / 6.0), mul(r, poly));
    let poly = add(c(0.5), mul(r, poly));
    let series = add(r, mul(mul(r, r), poly));
    let correction = _mm_set_pd(correction_b, correction_a);
    let result = add(scale, mul(scale, add(series, correction)));
    [
        _mm_cvtsd_f64(result),
        _mm_cvtsd_f64(_mm_unpackhi_pd(result, result)),
    ]
}

/// Whether [`reduced_exp`] holds for `x` (false for a NaN).
#[inline(always)]
fn reducible(x: f64) -> bool {
    x.abs() < REDUCTION_LIMIT
}

/// [`exp`] for `|x| <` [`REDUCTION_LIMIT`].
#[inline(always)]
fn reduced_exp(x: f64) -> f64 {
    let shifted = x * INV_LN2_32 + ROUNDING_SHIFT;
    let k = shifted - ROUNDING_SHIFT;
    // |k| < 2¹⁶, so the sum's bits differ from the shift's by exactly k.
    let k_int = shifted.to_bits().wrapping_sub(ROUNDING_SHIFT.to_bits()) as i64;
    let r = (x - k * LN2_32_HIGH) - k * LN2_32_LOW;
    // 2^(j/32) has the exponent 0; adding e to it gives 2^e·2^(j/32), e within the normal range.
    let (power, correction) = POWERS_OF_TWO[(k_int & 31) as usize];
    let scale = f64::from_bits(power.to_bits().wrapping_add(((k_int >> 5) as u64) << 52));
    let series = r + r
        * r
        * (0.5 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0)))));
    // 2^e·t·(1 + c)·(1 + series), the product c·series (< 10⁻¹⁸) left out.
    scale + scale * (series + correction)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(value: f64, reference: f64) -> f64 {
        let ulp = f64::from_bits(reference.abs().to_bits() + 1) - reference.abs();
        (value - reference).abs() / ulp
    }

    /// `a·b` exactly, as a rounded product and its error (Dekker, without FMA).
    fn two_product(a: f64, b: f64) -> (f64, f64) {
        let split = |x: f64| {
            let c = 134_217_729.0 * x;
            let high = c - (c - x);
            (high, x - high)
        };
        let product = a * b;
        let ((ah, al), (bh, bl)) = (split(a), split(b));
        (product, ((ah * bh - product) + ah * bl + al * bh) + al * bl)
    }

    #[test]
    fn the_powers_of_two_are_libms_to_an_ulp_and_their_corrections_exact() {
        let power = |j: usize| match j {
            32 => (2.0, 0.0),
            _ => POWERS_OF_TWO[j],
        };
        for j in 0..32 {
            let (t, c) = power(j);
            assert!(ulps(t, (j as f64 / 32.0).exp2()) <= 1.0, "2^({j}/32)");
            assert!(c.abs() <= f64::EPSILON / 2.0, "2^({j}/32)");
            // 2^(j/32)·2^(1/32) = 2^((j+1)/32) in double-double: with 2^(0/32) = 1 and
            // 2^(32/32) = 2 this pins every entry and its correction to ~10⁻³⁰, where an entry
            // without its correction is off by up to 10⁻¹⁶.
            let (t1, c1) = power(1);
            let (next, c_next) = power(j + 1);
            let (product, error) = two_product(t, t1);
            let deviation = (product - next) + error + product * (c + c1) - next * c_next;
            assert!(deviation.abs() <= 1e-30, "2^({j}/32): {deviation:e}");
        }
    }

    #[test]
    fn exp_is_within_an_ulp_of_libm() {
        let mut worst = 0.0_f64;
        let n: i32 = 400_000;
        for k in -n..=n {
            // Over the whole reduced range and past it, and down to tiny arguments.
            let x = REDUCTION_LIMIT * 1.01 * (k as f64 / n as f64).powi(3);
            for x in [x, x * 1e-4, x * 1e-12, x * 1e-300] {
                let (value, libm) = (exp(x), x.exp());
                if libm >= f64::MIN_POSITIVE {
                    worst = worst.max(ulps(value, libm));
                } else {
                    assert!((value - libm).abs() <= f64::MIN_POSITIVE, "exp({x:e})");
                }
            }
        }
        println!("exp: worst {worst} ulps against libm");
        assert!(worst <= 1.0, "{worst} ulps");
        for x in [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -800.0,
            709.5,
            708.0,
        ] {
            assert_eq!(exp(x).to_bits(), x.exp().to_bits(), "exp({x})");
        }
    }

    #[test]
    fn exp_pair_is_exp_in_each_lane_bit_for_bit() {
        let arguments = [
            0.0,
            -0.3,
            1.7,
            -45.25,
            -707.9,
            -708.0,
            -800.0,
            709.5,
            f64::NAN,
            f64::NEG_INFINITY,
            1e-300,
        ];
        for &a in &arguments {
            for &b in &arguments {
                let [ea, eb] = exp_pair([a, b]);
                assert_eq!(ea.to_bits(), exp(a).to_bits(), "exp_pair([{a}, {b}])[0]");
                assert_eq!(eb.to_bits(), exp(b).to_bits(), "exp_pair([{a}, {b}])[1]");
            }
        }
    }
}
