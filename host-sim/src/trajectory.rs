//! Reference trajectories of the test movements (SPEC §3, paper eqs 13–19) with analytic time derivatives
//! (SPEC §9.7): the blended sinusoid for the joint angle, the cosine for the joint stiffness and the C⁴
//! point-to-point steps.

use core::f64::consts::PI;

use rand::Rng;

use crate::math;

/// Delay D before motion starts, s (SPEC §3.1). The start value is held until then.
pub const DELAY_S: f64 = 0.3;
/// Length of a point-to-point transition, s, independent of the frequency (SPEC §3.4).
pub const TRANSITION_S: f64 = 0.5;

/// Tolerance on positions measured in samples, so that `k·dt` lands on the sample `k` it was computed from.
const SAMPLE_TOLERANCE: f64 = 1e-6;

/// Whether time `t_s` lies at or after sample `k` (within [`SAMPLE_TOLERANCE`]).
#[inline]
fn at_or_after(t_s: f64, dt_s: f64, k: usize) -> bool {
    t_s / dt_s >= k as f64 - SAMPLE_TOLERANCE
}

/// The first sample index with `k·dt ≥ t_s` (exact for times that are whole multiples of dt).
pub(crate) fn first_sample_at(t_s: f64, dt_s: f64) -> usize {
    let k = (t_s / dt_s - SAMPLE_TOLERANCE).ceil();
    if k <= 0.0 {
        0
    } else {
        k as usize
    }
}

/// The C⁴ smoothstep of eq. (13), `p(σ) = 126σ⁵ − 420σ⁶ + 540σ⁷ − 315σ⁸ + 70σ⁹`, and its first four derivatives
/// with respect to σ. Velocity, acceleration, jerk and snap vanish at σ = 0 and σ = 1.
pub fn smoothstep_c4(sigma: f64) -> [f64; 5] {
    let s = sigma;
    let s2 = s * s;
    let s3 = s2 * s;
    let s4 = s3 * s;
    [
        s4 * s * (126.0 + s * (-420.0 + s * (540.0 + s * (-315.0 + s * 70.0)))),
        s4 * (630.0 + s * (-2520.0 + s * (3780.0 + s * (-2520.0 + s * 630.0)))),
        s3 * (2520.0 + s * (-12600.0 + s * (22680.0 + s * (-17640.0 + s * 5040.0)))),
        s2 * (7560.0 + s * (-50400.0 + s * (113400.0 + s * (-105840.0 + s * 35280.0)))),
        s * (15120.0 + s * (-151200.0 + s * (453600.0 + s * (-529200.0 + s * 211680.0)))),
    ]
}

/// The sinusoidal joint-angle reference of SPEC §3.2: held at `center` until the blend window, which is centred on
/// the delay D and lasts `blend_s`; then `center + amplitude·sin(2πf·(t − D))`. Value and slope are continuous.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlendedSinusoid {
    /// c, rad.
    pub center: f64,
    /// A, rad.
    pub amplitude: f64,
    /// f, Hz.
    pub frequency_hz: f64,
    /// D, s.
    pub delay_s: f64,
    /// T_f, s (0.1 s in angle-sin/stiff-sin, 1/6 s in angle-sin/stiff-step).
    pub blend_s: f64,
    dt_s: f64,
    blend_start: usize,
    blend_end: usize,
}

impl BlendedSinusoid {
    /// The reference sampled with period `dt_s`.
    pub fn new(
        center: f64,
        amplitude: f64,
        frequency_hz: f64,
        delay_s: f64,
        blend_s: f64,
        dt_s: f64,
    ) -> Self {
        BlendedSinusoid {
            center,
            amplitude,
            frequency_hz,
            delay_s,
            blend_s,
            dt_s,
            blend_start: first_sample_at(delay_s - blend_s / 2.0, dt_s),
            blend_end: first_sample_at(delay_s + blend_s / 2.0, dt_s),
        }
    }

    /// Value and first four derivatives at time `t_s`. The pieces switch at the first samples at or after
    /// `D − T_f/2` and `D + T_f/2`.
    #[inline]
    pub fn eval(&self, t_s: f64) -> [f64; 5] {
        let piece = if !at_or_after(t_s, self.dt_s, self.blend_start) {
            0
        } else if !at_or_after(t_s, self.dt_s, self.blend_end) {
            1
        } else {
            2
        };
        self.eval_piece(piece, t_s)
    }

    /// [`BlendedSinusoid::eval`] at sample `k` (time `k·dt`), choosing the piece by integer comparison.
    #[inline]
    pub fn eval_sample(&self, k: usize) -> [f64; 5] {
        let piece = usize::from(k >= self.blend_start) + usize::from(k >= self.blend_end);
        self.eval_piece(piece, k as f64 * self.dt_s)
    }

    #[inline]
    fn eval_piece(&self, piece: usize, t_s: f64) -> [f64; 5] {
        let omega = 2.0 * PI * self.frequency_hz;
        let (c, a) = (self.center, self.amplitude);
        if piece == 0 {
            [c, 0.0, 0.0, 0.0, 0.0]
        } else if piece == 1 {
            // x1d = c + (A·K/ω)(1 − cos(ω(t − D + T_f/2))), K = πf / sin(πf·T_f) (SPEC §3.2).
            let gain = a * PI * self.frequency_hz / math::sin(PI * self.frequency_hz * self.blend_s);
            let (sin, cos) = math::sin_cos(omega * (t_s - self.delay_s + self.blend_s / 2.0));
            [
                c + gain / omega * (1.0 - cos),
                gain * sin,
                gain * omega * cos,
                -gain * omega * omega * sin,
                -gain * omega * omega * omega * cos,
            ]
        } else {
            let (sin, cos) = math::sin_cos(omega * (t_s - self.delay_s));
            let w2 = omega * omega;
            [
                c + a * sin,
                a * omega * cos,
                -a * w2 * sin,
                -a * w2 * omega * cos,
                a * w2 * w2 * sin,
            ]
        }
    }
}

/// The sinusoidal joint-stiffness reference of SPEC §3.3: `lo` until D, then `(lo+hi)/2 − (hi−lo)/2·cos(2πf_S(t − D))`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CosineStiffness {
    /// Lower end, N·m/rad (held before D).
    pub lo: f64,
    /// Upper end, N·m/rad.
    pub hi: f64,
    /// f_S, Hz.
    pub frequency_hz: f64,
    /// D, s.
    pub delay_s: f64,
    dt_s: f64,
    start: usize,
}

impl CosineStiffness {
    /// The reference sampled with period `dt_s`.
    pub fn new(lo: f64, hi: f64, frequency_hz: f64, delay_s: f64, dt_s: f64) -> Self {
        CosineStiffness {
            lo,
            hi,
            frequency_hz,
            delay_s,
            dt_s,
            start: first_sample_at(delay_s, dt_s),
        }
    }

    /// Value and first two derivatives at time `t_s`.
    #[inline]
    pub fn eval(&self, t_s: f64) -> [f64; 3] {
        self.eval_piece(at_or_after(t_s, self.dt_s, self.start), t_s)
    }

    /// [`CosineStiffness::eval`] at sample `k` (time `k·dt`).
    #[inline]
    pub fn eval_sample(&self, k: usize) -> [f64; 3] {
        self.eval_piece(k >= self.start, k as f64 * self.dt_s)
    }

    #[inline]
    fn eval_piece(&self, started: bool, t_s: f64) -> [f64; 3] {
        if !started {
            return [self.lo, 0.0, 0.0];
        }
        let omega = 2.0 * PI * self.frequency_hz;
        let (mid, half) = ((self.lo + self.hi) / 2.0, (self.hi - self.lo) / 2.0);
        let (sin, cos) = math::sin_cos(omega * (t_s - self.delay_s));
        [mid - half * cos, half * omega * sin, half * omega * omega * cos]
    }
}

/// A random point-to-point reference (SPEC §3.4): held at `initial` until `first_start`, then segment j moves from
/// the previous target to `targets[j]` along [`smoothstep_c4`] over `transition_samples` and holds it until the
/// segment's end (`step_samples` after its start).
#[derive(Debug, Clone, PartialEq)]
pub struct PointToPoint {
    /// Value held before the first transition.
    pub initial: f64,
    /// Target of each segment, drawn uniformly in the range.
    pub targets: Vec<f64>,
    /// Sample at which the first transition starts (`D/dt − transition/2` = 50).
    pub first_start: usize,
    /// Samples per segment (L_step/dt).
    pub step_samples: usize,
    /// Samples per transition (T_tr/dt = 500).
    pub transition_samples: usize,
    /// Sample period, s.
    pub dt_s: f64,
}

impl PointToPoint {
    /// Draws `segments` targets `y_f ~ U(lo, hi)` from `rng`.
    #[allow(clippy::too_many_arguments)]
    pub fn random(
        rng: &mut impl Rng,
        lo: f64,
        hi: f64,
        initial: f64,
        segments: usize,
        first_start: usize,
        step_samples: usize,
        transition_samples: usize,
        dt_s: f64,
    ) -> Self {
        let targets = (0..segments).map(|_| rng.random_range(lo..hi)).collect();
        PointToPoint {
            initial,
            targets,
            first_start,
            step_samples,
            transition_samples,
            dt_s,
        }
    }

    /// Value and first four derivatives at time `t_s` (sample `k` is `t_s = k·dt`). After the last segment the
    /// last target is held.
    #[inline]
    pub fn eval(&self, t_s: f64) -> [f64; 5] {
        let offset = t_s / self.dt_s - self.first_start as f64;
        if offset < -SAMPLE_TOLERANCE || self.targets.is_empty() {
            return [self.initial, 0.0, 0.0, 0.0, 0.0];
        }
        let offset = offset.max(0.0);
        let step = self.step_samples.max(1) as f64;
        let j = ((offset + SAMPLE_TOLERANCE) / step).floor() as usize;
        if j >= self.targets.len() {
            return [self.targets[self.targets.len() - 1], 0.0, 0.0, 0.0, 0.0];
        }
        let y_f = self.targets[j];
        let in_segment = (offset - j as f64 * step).max(0.0);
        let transition = self.transition_samples as f64;
        if in_segment >= transition - SAMPLE_TOLERANCE {
            return [y_f, 0.0, 0.0, 0.0, 0.0];
        }
        self.transition(j, in_segment / transition)
    }

    /// [`PointToPoint::eval`] at sample `k` (time `k·dt`), in integer arithmetic.
    #[inline]
    pub fn eval_sample(&self, k: usize) -> [f64; 5] {
        if k < self.first_start || self.targets.is_empty() {
            return [self.initial, 0.0, 0.0, 0.0, 0.0];
        }
        let offset = k - self.first_start;
        let step = self.step_samples.max(1);
        let j = offset / step;
        if j >= self.targets.len() {
            return [self.targets[self.targets.len() - 1], 0.0, 0.0, 0.0, 0.0];
        }
        let in_segment = offset - j * step;
        if in_segment >= self.transition_samples {
            return [self.targets[j], 0.0, 0.0, 0.0, 0.0];
        }
        self.transition(j, in_segment as f64 / self.transition_samples as f64)
    }

    /// Segment `j`'s transition at phase σ ∈ [0, 1).
    #[inline]
    fn transition(&self, j: usize, sigma: f64) -> [f64; 5] {
        let y_f = self.targets[j];
        let y_i = if j == 0 { self.initial } else { self.targets[j - 1] };
        let delta = y_f - y_i;
        let p = smoothstep_c4(sigma);
        let inv_t = 1.0 / (self.transition_samples as f64 * self.dt_s);
        [
            y_i + delta * p[0],
            delta * p[1] * inv_t,
            delta * p[2] * inv_t * inv_t,
            delta * p[3] * inv_t * inv_t * inv_t,
            delta * p[4] * inv_t * inv_t * inv_t * inv_t,
        ]
    }
}

/// The joint-angle reference of a movement.
#[derive(Debug, Clone, PartialEq)]
pub enum AngleReference {
    /// Blended sinusoid (angle-sin movements).
    Sinusoid(BlendedSinusoid),
    /// Random steps over the full range of motion (angle-step movements).
    PointToPoint(PointToPoint),
}

impl AngleReference {
    /// `[x1d, x1d', x1d'', x1d''', x1d'''']` at time `t_s`, rad and rad/sⁿ.
    #[inline]
    pub fn eval(&self, t_s: f64) -> [f64; 5] {
        match self {
            AngleReference::Sinusoid(s) => s.eval(t_s),
            AngleReference::PointToPoint(p) => p.eval(t_s),
        }
    }

    /// [`AngleReference::eval`] at sample `k`.
    #[inline]
    pub fn eval_sample(&self, k: usize) -> [f64; 5] {
        match self {
            AngleReference::Sinusoid(s) => s.eval_sample(k),
            AngleReference::PointToPoint(p) => p.eval_sample(k),
        }
    }
}

/// The joint-stiffness reference of a movement.
#[derive(Debug, Clone, PartialEq)]
pub enum StiffnessReference {
    /// Cosine (stiff-sin movements).
    Cosine(CosineStiffness),
    /// Random steps in the stiffness range (stiff-step movements).
    PointToPoint(PointToPoint),
}

impl StiffnessReference {
    /// `[Sd, Sd', Sd'']` at time `t_s`, N·m/rad and N·m/rad/sⁿ.
    #[inline]
    pub fn eval(&self, t_s: f64) -> [f64; 3] {
        match self {
            StiffnessReference::Cosine(c) => c.eval(t_s),
            StiffnessReference::PointToPoint(p) => {
                let v = p.eval(t_s);
                [v[0], v[1], v[2]]
            }
        }
    }

    /// [`StiffnessReference::eval`] at sample `k`.
    #[inline]
    pub fn eval_sample(&self, k: usize) -> [f64; 3] {
        match self {
            StiffnessReference::Cosine(c) => c.eval_sample(k),
            StiffnessReference::PointToPoint(p) => {
                let v = p.eval_sample(k);
                [v[0], v[1], v[2]]
            }
        }
    }
}
