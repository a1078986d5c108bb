//! The hidden layer's activation, tanh (MATLAB's `tansig`, SPEC §6.2), and the variants it was chosen from.
//!
//! | function | used by the network | max abs error on \[−12, 12\] (dense grid, vs f64 `tanh`) | cost |
//! |---|---|---|---|
//! | [`tanh_rational`] | always: it is [`tanh`] | ≤ [`TANH_RATIONAL_MAX_ABS_ERROR`] (3.6e-7) | 10 mul, 8 add, 1 div, 1 compare |
//! | [`tanh_libm`] (`libm::tanhf`) | never (comparison only) | ≤ [`TANH_LIBM_MAX_ABS_ERROR`] (1.2e-7, about 1 ulp) | an `expm1f`, branches |
//! | `tanh_micromath` (feature `micromath`) | never (comparison only) | ≤ `TANH_MICROMATH_MAX_ABS_ERROR` (1.1e-3) | micromath's `exp` + 1 div |
//!
//! One activation for every build and every path (the host estimator, the trainer's evaluation, the Python
//! package, the firmware, the C library and the exported C): a blob gives the same f32 bits wherever it runs. The
//! rational form is the one because it costs no accuracy a trained network shows (the crate's README, *One
//! activation*, compares the MAE of ten networks with each), takes a third of the instructions of `tanhf` on a
//! Cortex-M4F, and a code generator reproduces it operation for operation without porting a C library's `expm1f`.
//!
//! What a tanh error costs at the output: an error of at most ε in every hidden unit moves the estimate by at most
//! ε · Σⱼ|w2ⱼ| · (t_max − t_min)/2 radians ([`crate::Network::tanh_error_bound_rad`] computes this for a loaded
//! network). The README's tanh table gives that bound and the measured deviations for the golden network
//! (`examples/tanh_cost.rs` measures them).

/// Largest |`tanh_libm(x)` − tanh(x)| over the dense test grid (asserted by a test).
pub const TANH_LIBM_MAX_ABS_ERROR: f32 = 1.2e-7;

/// Largest |`tanh_rational(x)` − tanh(x)| over the dense test grid (asserted by a test), f32 rounding included.
pub const TANH_RATIONAL_MAX_ABS_ERROR: f32 = 3.6e-7;

/// Largest |`tanh_micromath(x)` − tanh(x)| over the dense test grid (asserted by a test).
#[cfg(feature = "micromath")]
pub const TANH_MICROMATH_MAX_ABS_ERROR: f32 = 1.1e-3;

/// The activation the network uses: [`tanh_rational`], in every build (no FMA is used anywhere, so it gives the
/// same bits on every IEEE-754 target; see [`crate::Network`]).
#[inline]
pub fn tanh(x: f32) -> f32 {
    tanh_rational(x)
}

/// The largest error of [`tanh`] ([`TANH_RATIONAL_MAX_ABS_ERROR`]).
pub const TANH_MAX_ABS_ERROR: f32 = TANH_RATIONAL_MAX_ABS_ERROR;

/// tanh by `libm::tanhf` (a port of musl's: accurate to about 1 ulp). For comparison only: the network uses
/// [`tanh`].
#[inline]
pub fn tanh_libm(x: f32) -> f32 {
    libm::tanhf(x)
}

/// |x| beyond which [`tanh_rational`] returns ±1 (tanh(9) = 1 − 3.0e-8, within f32 rounding of 1). Public so that
/// code generators (the C export) use these very constants.
pub const RATIONAL_CLAMP: f32 = 9.0;

/// Numerator coefficients of [`tanh_rational`]: tanh x ≈ x·P(x²)/Q(x²), P(s) = Σ pₖ sᵏ.
pub const RATIONAL_P: [f32; 5] = [
    0.999_999_9,
    0.133_731_74,
    0.003_486_551_3,
    2.047_128_1e-5,
    1.318_339_7e-8,
];

/// Denominator coefficients of [`tanh_rational`], Q(s) = Σ qₖ sᵏ.
pub const RATIONAL_Q: [f32; 5] = [1.0, 0.467_064_7, 0.025_841_868, 3.271_333_4e-4, 7.702_338e-7];

/// tanh by a rational approximation x·P(x²)/Q(x²) of degree (9, 8) on |x| ≤ 9, and ±1 beyond.
///
/// The coefficients are a near-minimax fit of tanh on \[0, 9\] (iteratively reweighted least squares on the
/// linearised error x·P − tanh·Q, done once offline for this crate and rounded to f32). All coefficients are
/// positive, so Horner's rule has no cancellation. Max abs error: [`TANH_RATIONAL_MAX_ABS_ERROR`]; the function is
/// odd and NaN gives NaN. It is not strictly monotone in f32, and near ±1 the rounding of P/Q may exceed 1 by a
/// few ulp (within the error bound); the result is not clamped, because on the Cortex-M4 (no `VMINNM`) each clamp
/// costs four instructions. |x| > 9 takes one comparison and returns ±1 (tanh 9 = 1 − 3.0e-8).
#[inline]
pub fn tanh_rational(x: f32) -> f32 {
    if x.abs() > RATIONAL_CLAMP {
        return if x > 0.0 { 1.0 } else { -1.0 };
    }
    let s = x * x;
    let [p0, p1, p2, p3, p4] = RATIONAL_P;
    let [q0, q1, q2, q3, q4] = RATIONAL_Q;
    let p = (((p4 * s + p3) * s + p2) * s + p1) * s + p0;
    let q = (((q4 * s + q3) * s + q2) * s + q1) * s + q0;
    x * p / q
}

/// tanh from micromath's `exp`: 1 − 2/(e^(2x) + 1). For comparison only: micromath's `exp` is accurate to about
/// 1e-3 relative, which costs far more than [`tanh_rational`] at the same speed.
#[cfg(feature = "micromath")]
#[inline]
pub fn tanh_micromath(x: f32) -> f32 {
    // Call the trait explicitly: on the host `x.exp()` would resolve to std's inherent method.
    let e = micromath::F32Ext::exp(2.0 * x);
    1.0 - 2.0 / (e + 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The largest |f(x) − tanh(x)| over x = −12 … 12 in steps of 2⁻¹⁴ (393 217 points, exact in f32).
    fn max_abs_error(f: fn(f32) -> f32) -> f64 {
        let mut worst = 0.0_f64;
        for k in -196_608..=196_608_i32 {
            let x = k as f32 / 16_384.0;
            let exact = (x as f64).tanh();
            worst = worst.max((f(x) as f64 - exact).abs());
        }
        worst
    }

    #[test]
    fn libm_tanh_is_within_its_documented_bound() {
        let worst = max_abs_error(tanh_libm);
        assert!(worst <= TANH_LIBM_MAX_ABS_ERROR as f64, "max abs error {worst:e}");
    }

    #[test]
    fn rational_tanh_is_within_its_documented_bound() {
        let worst = max_abs_error(tanh_rational);
        assert!(
            worst <= TANH_RATIONAL_MAX_ABS_ERROR as f64,
            "max abs error {worst:e}"
        );
        // Far better than micromath's exp (≈ 1e-3) can give: the reason the rational form exists.
        assert!(worst < 1e-6);
    }

    #[test]
    fn rational_tanh_is_odd_and_within_rounding_of_one() {
        let mut overshoot = 0.0_f32;
        for k in -196_608..=196_608_i32 {
            let x = k as f32 / 16_384.0;
            let y = tanh_rational(x);
            assert_eq!(y, -tanh_rational(-x), "odd at {x}");
            overshoot = overshoot.max(y.abs() - 1.0);
        }
        // Unclamped, P/Q may round above 1 by a few ulp, never by more than the error bound.
        assert!(
            overshoot <= TANH_RATIONAL_MAX_ABS_ERROR,
            "overshoot {overshoot:e}"
        );
        assert_eq!(tanh_rational(9.0 + 1e-6), 1.0);
        assert_eq!(tanh_rational(-9.5), -1.0);
    }

    #[test]
    fn rational_tanh_handles_infinities_and_nan() {
        assert_eq!(tanh_rational(f32::INFINITY), 1.0);
        assert_eq!(tanh_rational(f32::NEG_INFINITY), -1.0);
        assert_eq!(tanh_rational(f32::MAX), 1.0);
        assert!(tanh_rational(f32::NAN).is_nan());
        assert_eq!(tanh_rational(0.0), 0.0);
    }

    #[cfg(feature = "micromath")]
    #[test]
    fn micromath_tanh_is_within_its_documented_bound() {
        let worst = max_abs_error(tanh_micromath);
        assert!(
            worst <= TANH_MICROMATH_MAX_ABS_ERROR as f64,
            "max abs error {worst:e}"
        );
    }
}
