//! Error metrics of an estimator on one movement or data file, in degrees (SPEC §6.10).

use serde::{Deserialize, Serialize};

/// Error metrics of one estimator on one movement, in degrees (SPEC §6.10).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ErrorMetrics {
    /// Number of scored samples.
    pub samples: usize,
    /// Mean absolute error (°).
    pub mae_deg: f64,
    /// Root mean squared error (°).
    pub rmse_deg: f64,
    /// Largest absolute error (°).
    pub max_abs_deg: f64,
}

impl ErrorMetrics {
    /// The metrics of `estimate_rad` against `truth_rad` (same length; errors e = truth − estimate, SPEC §6.10).
    /// An empty input gives zero samples and NaN metrics.
    pub fn from_rad(truth_rad: &[f64], estimate_rad: &[f64]) -> ErrorMetrics {
        assert_eq!(
            truth_rad.len(),
            estimate_rad.len(),
            "truth and estimate lengths differ"
        );
        let n = truth_rad.len();
        let (mut sum_abs, mut sum_sq, mut max_abs) = (0.0_f64, 0.0_f64, 0.0_f64);
        for (t, e) in truth_rad.iter().zip(estimate_rad) {
            let err = t - e;
            sum_abs += err.abs();
            sum_sq += err * err;
            max_abs = max_abs.max(err.abs());
        }
        let nf = n as f64;
        let (mae, rmse, max) = if n == 0 {
            (f64::NAN, f64::NAN, f64::NAN)
        } else {
            (
                (sum_abs / nf).to_degrees(),
                (sum_sq / nf).sqrt().to_degrees(),
                max_abs.to_degrees(),
            )
        };
        ErrorMetrics {
            samples: n,
            mae_deg: mae,
            rmse_deg: rmse,
            max_abs_deg: max,
        }
    }
}

/// The evaluation of a model on one movement or data file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MovementReport {
    /// Scored samples (after the in-bounds filter, SPEC §9.6).
    pub samples: usize,
    /// Samples excluded because the joint left [π/2, 3π/2] (SPEC §9.6).
    pub excluded_out_of_bounds: usize,
    /// MAE of the f32 estimator (`estimator::Network::estimate`, the MCU code), °.
    pub mae_deg: f64,
    /// RMSE of the f32 estimator, °.
    pub rmse_deg: f64,
    /// Max |error| of the f32 estimator, °.
    pub max_abs_deg: f64,
    /// Fraction of samples the estimator flagged as extrapolating (an input outside the babbled range).
    pub extrapolating_fraction: f64,
    /// The same metrics for the f64 network (the trainer's `Mlp` with the same mapminmax), when available.
    pub f64: Option<ErrorMetrics>,
    /// `mae_deg` (f32) − `f64.mae_deg`: what running in f32 costs, °.
    pub f32_minus_f64_mae_deg: Option<f64>,
    /// Largest |f32 estimate − f64 estimate| over the samples, °.
    pub max_abs_f32_f64_difference_deg: Option<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_are_in_degrees() {
        let truth = [0.0, 0.0, 0.0, 0.0];
        let est = [0.01, -0.01, 0.02, 0.0];
        let m = ErrorMetrics::from_rad(&truth, &est);
        assert_eq!(m.samples, 4);
        assert!((m.mae_deg - (0.04_f64 / 4.0).to_degrees()).abs() < 1e-12);
        assert!((m.rmse_deg - (0.0006_f64 / 4.0).sqrt().to_degrees()).abs() < 1e-12);
        assert!((m.max_abs_deg - 0.02_f64.to_degrees()).abs() < 1e-12);
    }

    #[test]
    fn empty_metrics_have_zero_samples() {
        let m = ErrorMetrics::from_rad(&[], &[]);
        assert_eq!(m.samples, 0);
        assert!(m.mae_deg.is_nan());
    }
}
