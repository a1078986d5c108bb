//! The one tick-label formatter of every figure: plain numbers on linear axes (80, not 8.0e1; 1.3, not
//! 1.2999999999999998), powers of ten on log axes (10⁻³).

/// A linear axis's tick label at `value`, on an axis spanning `span` (max − min of its range): as many decimals as
/// ticks of about a twentieth of the span need, trailing zeros dropped, 0 for a value that is zero up to rounding of
/// the tick arithmetic; scientific notation (`2e-6`, `1.5e7`) only for a span below 10⁻³ or a value of 10⁶ and
/// more, where decimals would be unreadable. Empty for a non-finite value.
pub fn linear_tick_label(value: f64, span: f64) -> String {
    if !value.is_finite() {
        return String::new();
    }
    let span = if span.is_finite() && span != 0.0 {
        span.abs()
    } else {
        value.abs().max(1.0)
    };
    if value.abs() <= span * 1e-9 {
        return "0".to_string();
    }
    if span < 1e-3 || value.abs() >= 1e6 {
        return scientific(value);
    }
    let decimals = (-(span / 20.0).log10()).ceil().clamp(0.0, 9.0) as usize;
    trim_zeros(format!("{value:.decimals$}"))
}

/// A log axis's tick label at `value`, on an axis from `low` to `high`: `10ⁿ` at a power of ten; between them, where
/// the axis holds fewer than two powers of ten, the value in plain notation (`0.002`, `50`), otherwise nothing (the
/// powers label the axis, the other ticks are minor).
pub fn log_tick_label(value: f64, low: f64, high: f64) -> String {
    if !(value.is_finite() && value > 0.0) {
        return String::new();
    }
    let exponent = value.log10();
    let nearest = exponent.round();
    if (exponent - nearest).abs() < 1e-9 {
        return power_of_ten(nearest as i32);
    }
    let (low, high) = (low.min(high), low.max(high));
    let powers_in_range = if low > 0.0 && high.is_finite() {
        (high.log10() + 1e-9).floor() - (low.log10() - 1e-9).ceil() + 1.0
    } else {
        0.0
    };
    if powers_in_range >= 2.0 {
        return String::new();
    }
    // Two significant digits, in the notation of the axis's magnitude.
    let magnitude = nearest.min(exponent.floor());
    if !(-4.0..6.0).contains(&magnitude) {
        return scientific(value);
    }
    let decimals = (1.0 - magnitude).max(0.0) as usize;
    trim_zeros(format!("{value:.decimals$}"))
}

/// `10ⁿ` in superscript digits.
fn power_of_ten(exponent: i32) -> String {
    const SUPERSCRIPT: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut label = String::from("10");
    if exponent < 0 {
        label.push('⁻');
    }
    for digit in exponent.unsigned_abs().to_string().bytes() {
        label.push(SUPERSCRIPT[usize::from(digit - b'0')]);
    }
    label
}

/// Two significant digits in Rust's `e` notation, trailing zeros of the mantissa dropped: `2e-6`, `1.5e7`.
fn scientific(value: f64) -> String {
    let text = format!("{value:.1e}");
    match text.split_once('e') {
        Some((mantissa, exponent)) => format!("{}e{exponent}", trim_zeros(mantissa.to_string())),
        None => text,
    }
}

/// `2.50` → `2.5`, `2.00` → `2`, `-0.0` → `0`.
fn trim_zeros(mut text: String) -> String {
    if text.contains('.') {
        while text.ends_with('0') {
            text.pop();
        }
        if text.ends_with('.') {
            text.pop();
        }
    }
    if text == "-0" {
        text = "0".to_string();
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_ticks_are_plain_numbers_with_the_decimals_the_span_needs() {
        // A joint angle axis from −80° to 80°: whole degrees.
        for (value, label) in [(80.0, "80"), (-40.0, "-40"), (0.0, "0"), (20.0, "20")] {
            assert_eq!(linear_tick_label(value, 160.0), label);
        }
        // Time, 0-20 s: 2.0 is 2.
        assert_eq!(linear_tick_label(2.0, 20.0), "2");
        // Float artefacts of the tick arithmetic round away.
        assert_eq!(linear_tick_label(1.2999999999999998, 1.4), "1.3");
        assert_eq!(linear_tick_label(0.30000000000000004, 1.0), "0.3");
        // An error axis of ±1°: tenths, trailing zeros dropped.
        assert_eq!(linear_tick_label(0.8, 1.8), "0.8");
        assert_eq!(linear_tick_label(-0.25, 1.8), "-0.25");
        // Zero up to rounding is 0, never 2.2e-19 or -0.
        assert_eq!(linear_tick_label(2.2e-19, 90.0), "0");
        assert_eq!(linear_tick_label(-1e-12, 0.004), "0");
        assert_eq!(linear_tick_label(-0.00001, 10.0), "0");
        // Small spans keep their digits; tiny ones and huge values go scientific.
        assert_eq!(linear_tick_label(0.0015, 0.004), "0.0015");
        assert_eq!(linear_tick_label(2e-6, 1e-5), "2e-6");
        assert_eq!(linear_tick_label(1.5e7, 4e7), "1.5e7");
        assert_eq!(linear_tick_label(f64::NAN, 1.0), "");
        // A degenerate span still gives a label.
        assert_eq!(linear_tick_label(3.0, 0.0), "3");
    }

    #[test]
    fn log_ticks_are_powers_of_ten_and_plain_values_only_on_short_axes() {
        assert_eq!(log_tick_label(1e-3, 1e-5, 1.0), "10⁻³");
        assert_eq!(log_tick_label(1.0, 1e-5, 10.0), "10⁰");
        assert_eq!(log_tick_label(100.0, 1.0, 1e4), "10²");
        assert_eq!(log_tick_label(1e-12, 1e-14, 1.0), "10⁻¹²");
        // Minor ticks between powers are unlabelled on an axis of several decades...
        assert_eq!(log_tick_label(2e-3, 1e-5, 1.0), "");
        // ...and labelled on one that holds fewer than two powers of ten.
        assert_eq!(log_tick_label(2e-3, 1.5e-3, 8e-3), "0.002");
        assert_eq!(log_tick_label(5e-3, 1.5e-3, 2e-2), "0.005");
        assert_eq!(log_tick_label(50.0, 20.0, 90.0), "50");
        assert_eq!(log_tick_label(3e-7, 2e-7, 9e-7), "3e-7");
        assert_eq!(log_tick_label(0.0, 1e-3, 1.0), "");
        assert_eq!(log_tick_label(-1.0, 1e-3, 1.0), "");
    }
}
