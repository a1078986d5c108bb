//! Causal filters for what a controller needs and no sensor gives: the joint angle and velocity *now*, from joint
//! angle estimates that arrive a few samples late. Fixed-size state, no heap, no panics, f32 as on the MCU, so a
//! firmware computes exactly what the host simulation computed.

/// Predicts the joint angle and velocity `ahead` samples past the newest of a stream of angle samples, from the
/// parabola through the last three: with a, b, c the newest three, `d1 = a − b` and `d2 = a − 2b + c`,
///
/// - angle `ahead` samples on: `a + ahead·d1 + ahead·(ahead + 1)/2·d2`;
/// - velocity: the parabola's rise over the following sample, `(d1 + (ahead + 1)·d2) / dt`, the mean velocity over
///   the step a torque computed now is held for (with Euler integration at `dt`, exactly the state's velocity).
///
/// With fewer than three samples it falls back to a line (two samples) or the sample itself and velocity 0 (one).
/// The feedback-linearising controller of the test movements is very sensitive to lag: a plain backward-difference
/// velocity or a one-sample-late angle makes it lose track (see `host_sim::closed_loop`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointStatePredictor {
    inv_dt: f32,
    /// Newest first.
    history: [f32; 3],
    samples: u8,
}

impl JointStatePredictor {
    /// A predictor for samples `dt_s` apart; `None` unless `dt_s` is positive and finite.
    pub fn new(dt_s: f32) -> Option<JointStatePredictor> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return None;
        }
        Some(JointStatePredictor {
            inv_dt: 1.0 / dt_s,
            history: [0.0; 3],
            samples: 0,
        })
    }

    /// Adds the newest angle sample (rad) and returns the predicted (angle rad, velocity rad/s) `ahead` samples
    /// later.
    pub fn update(&mut self, angle_rad: f32, ahead: u16) -> (f32, f32) {
        self.history = [angle_rad, self.history[0], self.history[1]];
        self.samples = self.samples.saturating_add(1).min(3);
        let [a, b, c] = self.history;
        let d = f32::from(ahead);
        let d1 = if self.samples >= 2 { a - b } else { 0.0 };
        let d2 = if self.samples >= 3 { (a - b) - (b - c) } else { 0.0 };
        let angle = a + d * d1 + 0.5 * d * (d + 1.0) * d2;
        let velocity = (d1 + (d + 1.0) * d2) * self.inv_dt;
        (angle, velocity)
    }

    /// Forgets every sample.
    pub fn reset(&mut self) {
        self.samples = 0;
        self.history = [0.0; 3];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_parabola_is_predicted_exactly() {
        // x = k² at k = 0, 1, 2, 3 (dt = 1): the angle two samples on is (k + 2)², the velocity the rise to the
        // sample after, (k + 3)² − (k + 2)².
        let mut p = JointStatePredictor::new(1.0).unwrap();
        assert_eq!(p.update(0.0, 2), (0.0, 0.0), "one sample: itself, at rest");
        assert_eq!(p.update(1.0, 2), (3.0, 1.0), "two samples: a line");
        assert_eq!(p.update(4.0, 2), (16.0, 9.0));
        assert_eq!(p.update(9.0, 2), (25.0, 11.0));
        assert_eq!(
            p.update(16.0, 0),
            (16.0, 9.0),
            "ahead 0: the newest sample and the rise after it"
        );
        p.reset();
        assert_eq!(p.update(5.0, 1), (5.0, 0.0));
    }

    #[test]
    fn velocity_scales_with_the_sample_period() {
        let mut p = JointStatePredictor::new(1e-3).unwrap();
        for k in 0..3 {
            p.update(2e-3 * k as f32, 0);
        }
        let (_, v) = p.update(6e-3, 0);
        assert!((v - 2.0).abs() < 1e-3, "{v}");
    }

    #[test]
    fn bad_periods_are_refused() {
        assert!(JointStatePredictor::new(0.0).is_none());
        assert!(JointStatePredictor::new(f32::INFINITY).is_none());
    }
}
