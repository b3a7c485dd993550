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
    let reducible = x.abs() < REDUCTION_LIMIT;
    if !reducible {
        return x.exp();
    }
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
}
