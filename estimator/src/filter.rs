//! Causal filters, with fixed-size state, no heap, no panics, in f32 as on the MCU, so that a firmware computes
//! exactly what the host computed:
//!
//! - [`InputLowPass`] and [`InputFilterState`]: the low-pass a network trained on noisy sensors reads its inputs
//!   through (stored in the weight blob, version 2);
//! - [`JointStatePredictor`], [`JointObserver`]: what a controller needs and no sensor gives, the joint angle and
//!   velocity *now*, from joint angle estimates that arrive a few samples late.

use crate::error::BlobError;
use crate::sensory::SensorySet;

/// A causal first-order low-pass on every network input, y ← y + α·(x − y) with α = 1 − exp(−T/τ) (T the sample
/// period, τ the time constant), started at the first sample (y = x). A network trained on filtered inputs must
/// read them filtered the same way: the blob stores the filter (`BLOB.md`, version 2) and [`InputFilterState`]
/// applies it, in f32, identically on the host and the MCU.
///
/// Under real sensors the tension noise is white and the joint slow, so a low-pass of a millisecond or two takes
/// noise out faster than its lag adds error (`docs/sensors.md`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputLowPass {
    /// τ (s).
    pub time_constant_s: f32,
    /// T (s): the sample period of the data the network was trained on, which the filter is right for only.
    pub sample_period_s: f32,
    /// α = 1 − exp(−T/τ), what the filter multiplies by; 0 < α ≤ 1.
    pub alpha: f32,
}

impl InputLowPass {
    /// The low-pass of time constant `time_constant_s` at sample period `sample_period_s`; `None` unless both are
    /// positive and finite.
    pub fn new(time_constant_s: f32, sample_period_s: f32) -> Option<InputLowPass> {
        let ok = time_constant_s.is_finite()
            && time_constant_s > 0.0
            && sample_period_s.is_finite()
            && sample_period_s > 0.0;
        if !ok {
            return None;
        }
        let filter = InputLowPass {
            time_constant_s,
            sample_period_s,
            alpha: -libm::expm1f(-sample_period_s / time_constant_s),
        };
        filter.validate().ok().map(|()| filter)
    }

    /// Checks what a blob may hold: τ and T positive and finite, 0 < α ≤ 1
    /// ([`BlobError::InvalidInputFilter`] otherwise).
    pub fn validate(&self) -> Result<(), BlobError> {
        // Comparisons with NaN are false, so these refuse NaN too.
        let positive = |v: f32| v > 0.0 && v < f32::INFINITY;
        if positive(self.time_constant_s)
            && positive(self.sample_period_s)
            && self.alpha > 0.0
            && self.alpha <= 1.0
        {
            Ok(())
        } else {
            Err(BlobError::InvalidInputFilter)
        }
    }
}

/// One step of the input low-pass: y + α·(x − y), in f32, unfused (what every implementation computes).
#[inline]
pub(crate) fn low_pass_step(y: f32, x: f32, alpha: f32) -> f32 {
    y + alpha * (x - y)
}

/// The running state of a network's input filter over one stream of input frames: pass-through for a network
/// without one, else [`InputLowPass`] on each of up to [`SensorySet::MAX_INPUTS`] inputs. Make one per stream,
/// call [`apply`](Self::apply) on every frame in order, and [`reset`](Self::reset) when the stream restarts (or the
/// weights change).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputFilterState {
    filter: Option<InputLowPass>,
    state: [f32; SensorySet::MAX_INPUTS],
    primed: bool,
}

impl InputFilterState {
    /// The state of `filter` (`None`: pass-through), before the first frame.
    pub const fn new(filter: Option<InputLowPass>) -> InputFilterState {
        InputFilterState {
            filter,
            state: [0.0; SensorySet::MAX_INPUTS],
            primed: false,
        }
    }

    /// The filter applied.
    pub const fn filter(&self) -> Option<InputLowPass> {
        self.filter
    }

    /// Filters one frame of inputs in place (the first frame passes unchanged and starts the filter). Inputs beyond
    /// [`SensorySet::MAX_INPUTS`] pass unchanged.
    pub fn apply(&mut self, inputs: &mut [f32]) {
        let Some(filter) = self.filter else {
            return;
        };
        filter_frame(filter.alpha, self.primed, &mut self.state, inputs);
        self.primed = true;
    }

    /// Forgets the stream: the next frame starts the filter again.
    pub fn reset(&mut self) {
        self.primed = false;
        self.state = [0.0; SensorySet::MAX_INPUTS];
    }
}

/// One frame through the low-pass of `alpha`, in place: each input becomes its state's next value
/// ([`low_pass_step`]); an unprimed state (the first frame) takes the inputs exactly (y + 1·(x − y) need not be x).
/// Pairs beyond the shorter slice are left alone. Shared by [`InputFilterState::apply`] and the C surface.
pub(crate) fn filter_frame(alpha: f32, primed: bool, state: &mut [f32], inputs: &mut [f32]) {
    let pairs = inputs.iter_mut().zip(state.iter_mut());
    if primed {
        for (x, y) in pairs {
            *y = low_pass_step(*y, *x, alpha);
            *x = *y;
        }
    } else {
        for (x, y) in pairs {
            *y = *x;
        }
    }
}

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

/// The joint's equation of motion, I·ẍ1 = −b·ẋ1 − G·sin x1 + r_j·(f1 − f2) (SPEC §1.4, no contact), in f32 for
/// [`JointObserver`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointModel {
    /// I_j, kg·m².
    pub inertia_kg_m2: f32,
    /// b_j, N·m·s/rad.
    pub damping_nms_per_rad: f32,
    /// G = m_j·g·L_cm, N·m.
    pub gravity_torque_nm: f32,
    /// r_j, m.
    pub moment_arm_m: f32,
}

impl JointModel {
    /// ẍ1 (rad/s²) at angle `angle_rad`, velocity `velocity_rad_s` and tendon tensions `tensions_n`.
    pub fn acceleration(&self, angle_rad: f32, velocity_rad_s: f32, tensions_n: [f32; 2]) -> f32 {
        (-self.damping_nms_per_rad * velocity_rad_s - self.gravity_torque_nm * libm::sinf(angle_rad)
            + self.moment_arm_m * (tensions_n[0] - tensions_n[1]))
            / self.inertia_kg_m2
    }
}

/// Joint angle and velocity from the tendon tensions the sensors measure and the network's angle estimates: a
/// second-order observer on the joint's equation of motion ([`JointModel`]).
///
/// Each step the state is corrected by the estimate that has just arrived (of the angle `delay` steps ago, compared
/// with what the observer believed of that step), then read by the controller, then advanced one explicit Euler step
/// (the plant's own integrator at 1 kHz) with the tensions measured at this step. The correction gains are those of a
/// critically damped second-order loop of natural frequency ω = 2π·`bandwidth_hz`: L1 = 2ω·dt on the angle,
/// L2 = ω²·dt on the velocity. Below the bandwidth the state follows the estimates; above it, it follows the
/// tensions through the model. The estimate's error, a smooth function of the state, then reaches the velocity only
/// below the bandwidth, where the predictor ([`JointStatePredictor`]) passes its derivative at every frequency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointObserver {
    model: JointModel,
    dt_s: f32,
    gain_angle: f32,
    gain_velocity: f32,
    angle_rad: f32,
    velocity_rad_s: f32,
    /// The observer's angle of the last `delay + 1` steps, the current one at `head`.
    history: [f32; JointObserver::MAX_DELAY_SAMPLES as usize + 1],
    head: usize,
    delay: u16,
    started: bool,
}

impl JointObserver {
    /// The largest delay the history holds.
    pub const MAX_DELAY_SAMPLES: u16 = 15;

    /// An observer of `model` at sample period `dt_s`, correction bandwidth `bandwidth_hz`, for estimates arriving
    /// `delay_samples` late; `None` unless dt and the bandwidth are positive and finite, 2ω·dt < 1 (the loop is
    /// stable at dt), the model's inertia is positive and the delay at most [`Self::MAX_DELAY_SAMPLES`].
    pub fn new(model: JointModel, dt_s: f32, bandwidth_hz: f32, delay_samples: u16) -> Option<JointObserver> {
        let omega = 2.0 * core::f32::consts::PI * bandwidth_hz;
        let ok = dt_s.is_finite()
            && dt_s > 0.0
            && bandwidth_hz.is_finite()
            && bandwidth_hz > 0.0
            && 2.0 * omega * dt_s < 1.0
            && model.inertia_kg_m2.is_finite()
            && model.inertia_kg_m2 > 0.0
            && delay_samples <= Self::MAX_DELAY_SAMPLES;
        ok.then_some(JointObserver {
            model,
            dt_s,
            gain_angle: 2.0 * omega * dt_s,
            gain_velocity: omega * omega * dt_s,
            angle_rad: 0.0,
            velocity_rad_s: 0.0,
            history: [0.0; Self::MAX_DELAY_SAMPLES as usize + 1],
            head: 0,
            delay: delay_samples,
            started: false,
        })
    }

    /// Whether [`start`](Self::start) has been called since the observer was made or reset.
    pub fn started(&self) -> bool {
        self.started
    }

    /// Starts from a known state (the joint at rest at the first estimate, say); the history reads as that angle.
    pub fn start(&mut self, angle_rad: f32, velocity_rad_s: f32) {
        self.angle_rad = angle_rad;
        self.velocity_rad_s = velocity_rad_s;
        self.history = [angle_rad; Self::MAX_DELAY_SAMPLES as usize + 1];
        self.started = true;
    }

    /// Corrects the current state with `estimate_rad`, the network's angle of the step `delay` steps ago.
    pub fn correct(&mut self, estimate_rad: f32) {
        let len = self.history.len();
        let then = self.history[(self.head + len - usize::from(self.delay)) % len];
        let innovation = estimate_rad - then;
        let (d_angle, d_velocity) = (self.gain_angle * innovation, self.gain_velocity * innovation);
        self.angle_rad += d_angle;
        self.velocity_rad_s += d_velocity;
        // What the observer believes of the past steps moves with it.
        for past in self.history.iter_mut() {
            *past += d_angle;
        }
    }

    /// The current (angle rad, velocity rad/s).
    pub fn state(&self) -> (f32, f32) {
        (self.angle_rad, self.velocity_rad_s)
    }

    /// Advances one step with the tendon tensions `tensions_n` measured at this step.
    pub fn advance(&mut self, tensions_n: [f32; 2]) {
        let acceleration = self
            .model
            .acceleration(self.angle_rad, self.velocity_rad_s, tensions_n);
        self.angle_rad += self.dt_s * self.velocity_rad_s;
        self.velocity_rad_s += self.dt_s * acceleration;
        self.head = (self.head + 1) % self.history.len();
        self.history[self.head] = self.angle_rad;
    }

    /// Forgets the state (call [`start`](Self::start) again).
    pub fn reset(&mut self) {
        self.started = false;
        self.angle_rad = 0.0;
        self.velocity_rad_s = 0.0;
        self.history = [0.0; Self::MAX_DELAY_SAMPLES as usize + 1];
        self.head = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_input_low_pass_starts_at_the_first_frame_and_follows_a_step_exponentially() {
        let filter = InputLowPass::new(2e-3, 1e-3).unwrap();
        assert!((filter.alpha - (1.0 - (-0.5f64).exp()) as f32).abs() < 1e-7);
        let mut state = InputFilterState::new(Some(filter));
        let mut frame = [1.0, -2.0];
        state.apply(&mut frame);
        assert_eq!(frame, [1.0, -2.0], "the first frame passes");
        let mut distance = [0.0f32; 2];
        for k in 1..=6 {
            let mut frame = [3.0, -2.0];
            state.apply(&mut frame);
            distance[0] = 3.0 - frame[0];
            let expected = 2.0 * (-0.5f64 * k as f64).exp();
            assert!(
                (f64::from(distance[0]) - expected).abs() < 1e-5,
                "step {k}: {distance:?} vs {expected}"
            );
            assert_eq!(frame[1], -2.0, "a constant input stays put");
        }
        state.reset();
        let mut frame = [7.0, 8.0];
        state.apply(&mut frame);
        assert_eq!(frame, [7.0, 8.0], "after a reset the next frame starts again");
    }

    #[test]
    fn without_a_filter_inputs_pass_and_bad_filters_are_refused() {
        let mut state = InputFilterState::new(None);
        for _ in 0..3 {
            let mut frame = [0.1, 0.2, 0.3];
            state.apply(&mut frame);
            assert_eq!(frame, [0.1, 0.2, 0.3]);
        }
        for (tau, dt) in [
            (0.0, 1e-3),
            (-1e-3, 1e-3),
            (1e-3, 0.0),
            (f32::NAN, 1e-3),
            (1e-3, f32::INFINITY),
        ] {
            assert_eq!(InputLowPass::new(tau, dt), None, "τ {tau}, T {dt}");
        }
        let mut bad = InputLowPass::new(1e-3, 1e-3).unwrap();
        bad.alpha = 1.5;
        assert_eq!(bad.validate(), Err(BlobError::InvalidInputFilter));
        bad.alpha = 0.0;
        assert_eq!(bad.validate(), Err(BlobError::InvalidInputFilter));
        // A very long time constant still gives a usable (tiny, positive) α; a very short one α = 1.
        assert!(InputLowPass::new(1e3, 1e-3).unwrap().alpha > 0.0);
        assert_eq!(InputLowPass::new(1e-9, 1e-3).unwrap().alpha, 1.0);
    }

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

    const MODEL: JointModel = JointModel {
        inertia_kg_m2: 1.15e-2,
        damping_nms_per_rad: 1.0e-4,
        gravity_torque_nm: 0.45,
        moment_arm_m: 0.05,
    };

    /// The model's own Euler trajectory under tensions that swing the joint, (angle, velocity, tensions) per step.
    fn swing(steps: usize) -> impl Iterator<Item = (f32, f32, [f32; 2])> {
        let (mut angle, mut velocity) = (3.0f32, 0.0f32);
        (0..steps).map(move |k| {
            let t = k as f32 * 1e-3;
            let tensions = [20.0 + 9.0 * libm::sinf(6.0 * t), 20.0 - 4.0 * libm::cosf(3.0 * t)];
            let now = (angle, velocity, tensions);
            let a = MODEL.acceleration(angle, velocity, tensions);
            angle += 1e-3 * velocity;
            velocity += 1e-3 * a;
            now
        })
    }

    #[test]
    fn with_exact_estimates_the_observer_follows_the_model_exactly() {
        let mut o = JointObserver::new(MODEL, 1e-3, 2.0, 0).unwrap();
        o.start(3.0, 0.0);
        for (angle, velocity, tensions) in swing(3000) {
            o.correct(angle);
            let (a, v) = o.state();
            assert!(
                (a - angle).abs() < 1e-4 && (v - velocity).abs() < 1e-3,
                "{a} {v} vs {angle} {velocity}"
            );
            o.advance(tensions);
        }
    }

    #[test]
    fn a_wrong_start_and_late_estimates_are_corrected_and_a_smooth_estimate_error_barely_reaches_the_velocity(
    ) {
        for delay in [0u16, 1, 3] {
            let mut o = JointObserver::new(MODEL, 1e-3, 2.0, delay).unwrap();
            let mut p = JointStatePredictor::new(1e-3).unwrap();
            o.start(2.9, 0.5);
            let truth: heapless::Vec<(f32, f32, [f32; 2]), 4000> = swing(4000).collect();
            let (mut worst_observer, mut worst_predictor) = (0.0f32, 0.0f32);
            for (k, &(angle, velocity, tensions)) in truth.iter().enumerate() {
                if k >= usize::from(delay) {
                    // The estimate of the step `delay` ago, off by a smooth function of the state (1e-3 rad).
                    let (then, _, _) = truth[k - usize::from(delay)];
                    let estimate = then + 1e-3 * libm::sinf(4.0 * then);
                    o.correct(estimate);
                    let (_, v_predicted) = p.update(estimate, delay);
                    if k > 3000 {
                        worst_predictor = worst_predictor.max((v_predicted - velocity).abs());
                    }
                }
                let (a, v) = o.state();
                if k > 3000 {
                    assert!(
                        (a - angle).abs() < 3e-3,
                        "delay {delay}, step {k}: angle {a} vs {angle}"
                    );
                    worst_observer = worst_observer.max((v - velocity).abs());
                }
                o.advance(tensions);
            }
            assert!(
                worst_observer < 0.2 * worst_predictor,
                "delay {delay}: velocity error {worst_observer} (observer) vs {worst_predictor} (predictor)"
            );
        }
    }

    #[test]
    fn unstable_or_bad_settings_are_refused() {
        assert!(JointObserver::new(MODEL, 1e-3, 0.0, 0).is_none());
        assert!(JointObserver::new(MODEL, 1e-3, f32::NAN, 0).is_none());
        assert!(JointObserver::new(MODEL, 1e-3, 100.0, 0).is_none(), "2ω·dt ≥ 1");
        assert!(JointObserver::new(MODEL, 0.0, 1.0, 0).is_none());
        assert!(JointObserver::new(MODEL, 1e-3, 1.0, JointObserver::MAX_DELAY_SAMPLES + 1).is_none());
        let no_inertia = JointModel {
            inertia_kg_m2: 0.0,
            ..MODEL
        };
        assert!(JointObserver::new(no_inertia, 1e-3, 1.0, 0).is_none());
        let mut o = JointObserver::new(MODEL, 1e-3, 1.0, JointObserver::MAX_DELAY_SAMPLES).unwrap();
        assert!(!o.started());
        o.start(1.0, 0.0);
        assert!(o.started());
        o.reset();
        assert!(!o.started());
    }
}
