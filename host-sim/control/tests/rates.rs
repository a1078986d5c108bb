//! The load cells' rate filters (`TensionRateState`): the parabola's rise over the next sample and the
//! second-order tracking filter.

use insideout_control::{RateFilter, Real, TensionRateState};

/// f(k) = a + b·k + c·k² of each tendon.
fn quadratic(coefficients: [[f64; 3]; 2], k: f64) -> [f64; 2] {
    coefficients.map(|[a, b, c]| a + b * k + c * k * k)
}

fn parabola_on_a_quadratic<F: Real>(dt: f64, tolerance: f64) {
    let coefficients = [[120.0, 3.0, -2.0], [35.0, -1.0, 0.5]];
    let mut rates = TensionRateState::new(RateFilter::Parabola, F::of(dt));
    for k in 0..12 {
        let read = quadratic(coefficients, k as f64).map(F::of);
        let (tensions, rate) = rates.update(read);
        assert_eq!(tensions, read, "step {k}: the readings pass as read");
        let want: [f64; 2] = match k {
            // One reading: no rate yet.
            0 => [0.0; 2],
            // Two: the backward difference.
            1 => core::array::from_fn(|i| (read[i].to_f64() - quadratic(coefficients, 0.0)[i]) / dt),
            // From three on: the quadratic's rise from this reading to the next, f(k + 1) − f(k) = b + c·(2k
            // + 1), per dt.
            _ => coefficients.map(|[_, b, c]| (b + c * (2.0 * k as f64 + 1.0)) / dt),
        };
        for i in 0..2 {
            assert!(
                (rate[i].to_f64() - want[i]).abs() <= tolerance * want[i].abs().max(1.0 / dt),
                "step {k}, tendon {}: rate {:?} vs {}",
                i + 1,
                rate[i],
                want[i]
            );
        }
    }
}

#[test]
fn the_parabola_is_the_next_steps_rise_of_a_quadratic() {
    // dt = 2⁻¹⁰ s and integer readings: every operation is exact.
    parabola_on_a_quadratic::<f64>(1.0 / 1024.0, 0.0);
    parabola_on_a_quadratic::<f32>(1.0 / 1024.0, 0.0);
    parabola_on_a_quadratic::<f64>(1e-3, 1e-12);
    parabola_on_a_quadratic::<f32>(1e-3, 1e-5);
}

#[test]
fn the_tracking_filter_converges_to_a_ramps_slope_and_passes_the_readings() {
    let dt = 1e-3;
    for bandwidth_hz in [20.0, 70.0] {
        let slopes = [250.0, -40.0];
        let mut rates = TensionRateState::new(RateFilter::Tracking { bandwidth_hz }, dt);
        let omega = 2.0 * std::f64::consts::PI * bandwidth_hz;
        let mut last = [f64::NAN; 2];
        for k in 0..1500 {
            let t = k as f64 * dt;
            let read = [80.0 + slopes[0] * t, 60.0 + slopes[1] * t];
            let (tensions, rate) = rates.update(read);
            assert_eq!(
                tensions, read,
                "{bandwidth_hz} Hz, step {k}: the readings pass as read"
            );
            if k == 0 {
                // The filter starts at the first reading, at rest.
                assert_eq!(rate, [0.0; 2]);
            }
            // Early on the rate lags the slope: one step in, y'' = ω²·slope·dt for one dt, a rate of
            // (ω·dt)²·slope.
            if k == 1 {
                for i in 0..2 {
                    let want = (omega * dt) * (omega * dt) * slopes[i];
                    assert!(
                        (rate[i] - want).abs() <= 1e-9 * want.abs(),
                        "{bandwidth_hz} Hz: {rate:?}"
                    );
                }
            }
            last = rate;
        }
        // After 1.5 s (many times the 2/ω settling time) the slope, to rounding.
        assert!(1.5 * omega > 100.0);
        for i in 0..2 {
            assert!(
                (last[i] - slopes[i]).abs() <= 1e-6 * slopes[i].abs(),
                "{bandwidth_hz} Hz, tendon {}: {} vs slope {}",
                i + 1,
                last[i],
                slopes[i]
            );
        }
    }
}

#[test]
fn the_tracking_filter_lags_a_step_by_its_bandwidth() {
    // A step of 10 N: the rate rises and decays (critically damped), its integral the step itself.
    let dt = 1e-3;
    let mut rates = TensionRateState::new(RateFilter::Tracking { bandwidth_hz: 70.0 }, dt);
    rates.update([50.0, 50.0]);
    let mut integral = 0.0;
    let mut peak: f64 = 0.0;
    for _ in 0..2000 {
        let (_, rate) = rates.update([60.0, 50.0]);
        assert_eq!(rate[1], 0.0, "the other tendon is still");
        assert!(rate[0] >= -1e-9, "critically damped: no undershoot ({})", rate[0]);
        integral += dt * rate[0];
        peak = peak.max(rate[0]);
    }
    assert!((integral - 10.0).abs() < 1e-6, "{integral}");
    // The continuous filter's peak rate for a step h is h·ω/e (at t = 1/ω).
    let omega = 2.0 * std::f64::consts::PI * 70.0;
    let continuous_peak = 10.0 * omega / std::f64::consts::E;
    assert!(
        (peak / continuous_peak - 1.0).abs() < 0.4,
        "peak {peak} vs continuous {continuous_peak}"
    );
}

#[test]
fn reset_forgets_every_reading() {
    for filter in [RateFilter::Parabola, RateFilter::Tracking { bandwidth_hz: 70.0 }] {
        let fresh = TensionRateState::new(filter, 1e-3);
        let mut used = fresh;
        for k in 0..10 {
            used.update([100.0 + 5.0 * k as f64, 40.0 - 2.0 * k as f64]);
        }
        assert_ne!(used, fresh, "{filter:?}: the readings are kept");
        used.reset();
        assert_eq!(used, fresh, "{filter:?}");
        // And it runs as a fresh filter: the first reading has no rate, the second none of the old ones.
        let mut other = fresh;
        for read in [[10.0, 20.0], [12.0, 19.0], [15.0, 17.0], [15.0, 17.0]] {
            assert_eq!(used.update(read), other.update(read), "{filter:?}");
        }
        let mut again = fresh;
        again.update([500.0, 500.0]);
        again.reset();
        assert_eq!(
            again.update([10.0, 20.0]),
            ([10.0, 20.0], [0.0, 0.0]),
            "{filter:?}"
        );
    }
}
