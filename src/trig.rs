//! Sine and cosine without a libm call, for the two time-dependent signals of the loop: the
//! plant's disturbance `d(t)` and the controller's reference `x_d(t)`.

/// Below this `|x|` [`sin_cos`] reduces `x` itself: `k = round(x·2/π) < 2¹⁷`, so `k` times either
/// of the two 33-bit leading parts of π/2 is exact.
const REDUCTION_LIMIT: f64 = 1e5;
/// π/2 in three parts: 33 bits, the next 33 bits, the rest (rounded).
const FRAC_PI_2_HIGH: f64 = 1.570_796_326_734_125_6;
const FRAC_PI_2_MID: f64 = 6.077_100_506_303_966e-11;
const FRAC_PI_2_LOW: f64 = 2.022_266_248_795_950_6e-21;
/// `1.5·2⁵²`: adding and subtracting it rounds a double below 2⁵¹ to the nearest integer,
/// without a call to libm's `round` (no SSE4.1 in the baseline x86-64 target); the sum's bits
/// differ from the shift's by that integer.
pub(crate) const ROUNDING_SHIFT: f64 = 6_755_399_441_055_744.0;

/// `1/n!` for `n ≤ 17`, each rounded once (the factorials are exact: 17! < 2⁵³).
const INVERSE_FACTORIAL: [f64; 18] = {
    let mut table = [1.0; 18];
    let mut factorial = 1.0;
    let mut n = 1;
    while n < 18 {
        factorial *= n as f64;
        table[n] = 1.0 / factorial;
        n += 1;
    }
    table
};

/// `sin(x)` and `cos(x)` without a call: libm's (`sincos`) costs more than the whole
/// reduction and series here, and its call clobbers every floating-point register of the step.
/// `x` is reduced by π/2 to `|r| ≤ π/4` (Cody–Waite, three parts of π/2), the Taylor series of
/// both go to the first term below 10⁻¹⁷ (`r¹⁷/17!` and `r¹⁶/16!`); beyond
/// `REDUCTION_LIMIT` = 10⁵ (and for a NaN) it is libm's.
// Inlined: a call would clobber every floating-point register of the step around it.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    // False for a NaN too, which libm's handles.
    let reducible = x.abs() < REDUCTION_LIMIT;
    if !reducible {
        return x.sin_cos();
    }
    let shifted = x * std::f64::consts::FRAC_2_PI + ROUNDING_SHIFT;
    let k = shifted - ROUNDING_SHIFT;
    let r = ((x - k * FRAC_PI_2_HIGH) - k * FRAC_PI_2_MID) - k * FRAC_PI_2_LOW;
    let r2 = r * r;
    let f = |n: usize| INVERSE_FACTORIAL[n];
    let sin_series = -f(3)
        + r2 * (f(5)
            + r2 * (-f(7)
                + r2 * (f(9) + r2 * (-f(11) + r2 * (f(13) + r2 * (-f(15) + r2 * f(17)))))));
    let cos_series = -f(2)
        + r2 * (f(4)
            + r2 * (-f(6)
                + r2 * (f(8) + r2 * (-f(10) + r2 * (f(12) + r2 * (-f(14) + r2 * f(16)))))));
    let sin = r + r * r2 * sin_series;
    let cos = 1.0 + r2 * cos_series;
    // The quadrant k mod 4, from the last bits of `shifted` = 1.5·2⁵² + k, whose unit in the
    // last place is 1 (its mantissa is 2⁵¹ + k, and 4 divides 2⁵¹): no float-to-integer cast.
    match shifted.to_bits() & 3 {
        0 => (sin, cos),
        1 => (cos, -sin),
        2 => (-sin, -cos),
        _ => (-cos, sin),
    }
}

/// Up to this angle [`small_angle_sin_cos`] is as accurate as libm.
pub const SMALL_ANGLE: f64 = 1.0 / 128.0;

/// `sin(b)` and `cos(b)` for `|b| ≤ 2⁻⁷` by their Taylor series: the first term left out is
/// `b⁹/9!` (relative `b⁸/9! < 4·10⁻²³`) and `b⁸/8!` (`< 4·10⁻²²`), far below an ulp.
pub fn small_angle_sin_cos(b: f64) -> (f64, f64) {
    let b2 = b * b;
    let sin = b + b * b2 * (-1.0 / 6.0 + b2 * (1.0 / 120.0 - b2 * (1.0 / 5040.0)));
    let cos = 1.0 + b2 * (-0.5 + b2 * (1.0 / 24.0 - b2 * (1.0 / 720.0)));
    (sin, cos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_angle_sine_and_cosine_are_within_an_ulp_of_libm() {
        let ulp = |x: f64| f64::from_bits(x.abs().to_bits() + 1) - x.abs();
        let n: i32 = 20_000;
        for k in -n..=n {
            // Evenly over [−2⁻⁷, 2⁻⁷], and geometrically down to 1e-300.
            let b = SMALL_ANGLE * k as f64 / n as f64;
            let tiny = 1e-300_f64.powf(k.abs() as f64 / n as f64) * SMALL_ANGLE * k.signum() as f64;
            for b in [b, tiny] {
                let (sin, cos) = small_angle_sin_cos(b);
                let (libm_sin, libm_cos) = b.sin_cos();
                assert!((sin - libm_sin).abs() <= ulp(libm_sin), "sin({b:e})");
                assert!((cos - libm_cos).abs() <= ulp(libm_cos), "cos({b:e})");
            }
        }
    }

    #[test]
    fn sine_and_cosine_are_within_an_ulp_or_two_of_libm() {
        let ulp = |x: f64| f64::from_bits(x.abs().to_bits() + 1) - x.abs();
        let (mut worst_sin, mut worst_cos) = (0.0_f64, 0.0_f64);
        let n: i32 = 200_000;
        for k in -n..=n {
            // Over every quadrant out to the reduction limit (and past it), plus small angles.
            let x = REDUCTION_LIMIT * 1.2 * (k as f64 / n as f64).powi(3);
            for x in [x, x * 1e-3, x * 1e-9, x * 1e-250] {
                let (sin, cos) = sin_cos(x);
                let (libm_sin, libm_cos) = x.sin_cos();
                // In ulps of the value, or of 2⁻²⁶ near a zero of sin or cos, where the error is
                // absolute (the reduced angle's rounding).
                let scale = |v: f64| ulp(v.abs().max(2f64.powi(-26)));
                worst_sin = worst_sin.max((sin - libm_sin).abs() / scale(libm_sin));
                worst_cos = worst_cos.max((cos - libm_cos).abs() / scale(libm_cos));
            }
        }
        assert!(
            worst_sin <= 2.0 && worst_cos <= 2.0,
            "{worst_sin} / {worst_cos} ulps"
        );
        for x in [f64::NAN, f64::INFINITY, -1e300, 1e5, -1e5 - 1.0] {
            let ((sin, cos), (libm_sin, libm_cos)) = (sin_cos(x), x.sin_cos());
            assert_eq!(
                [sin, cos].map(f64::to_bits),
                [libm_sin, libm_cos].map(f64::to_bits)
            );
        }
    }
}
