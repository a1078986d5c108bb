//! The estimator network in f64: R inputs → H tanh units → 1 linear output (SPEC §6.2).
//!
//! The network works in *normalised* units: its inputs and its output are in mapminmax [−1, 1] space
//! (SPEC §6.3); [`crate::data::TrainingData`] holds the maps to and from physical units.
//!
//! # Parameter layout
//! [`Mlp::params`] holds every weight and bias in one vector, in this order (the same order as
//! `estimator::NetworkWeights`, so the weights can be handed over block by block as f32 slices):
//!
//! | block | length | element |
//! |---|---|---|
//! | `w1` | H·R | `w1[j·R + i]`: input i → hidden unit j (row-major H × R) |
//! | `b1` | H | bias of hidden unit j |
//! | `w2` | H | hidden unit j → output |
//! | `b2` | 1 | output bias |
//!
//! so P = H·(R + 2) + 1 parameters (121 for R = 6, H = 15).

use std::fmt;

/// tanh(x), branch-free so that loops over many values vectorise; within a few ulp of `f64::tanh`.
///
/// With a = |x| and y = −2a: expm1(y) = 2ⁿ·expm1(r) + (2ⁿ − 1), n = round(y/ln 2), |r| ≤ ln 2 / 2, and expm1(r)
/// from its Taylor series to r¹³ (truncation < 1e-17); then tanh(a) = −expm1(y)/(2 + expm1(y)), sign from x.
#[inline(always)]
pub fn tanh(x: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000); // ln 2, upper 32 bits
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76); // ln 2 − LN2_HI
    const ROUND: f64 = 6_755_399_441_055_744.0; // 1.5·2⁵², adding it rounds to an integer
    let y = -2.0 * x.abs();
    let y = if y < -40.0 { -40.0 } else { y }; // tanh(20) = 1 in f64
    let shifted = y * LOG2E + ROUND;
    let n = shifted - ROUND;
    let r = (y - n * LN2_HI) - n * LN2_LO;
    // expm1(r) = r + r²/2! + … + r¹³/13!
    let mut p = 1.0 / 6_227_020_800.0;
    p = p * r + 1.0 / 479_001_600.0;
    p = p * r + 1.0 / 39_916_800.0;
    p = p * r + 1.0 / 3_628_800.0;
    p = p * r + 1.0 / 362_880.0;
    p = p * r + 1.0 / 40_320.0;
    p = p * r + 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    let em_r = r + r * r * p;
    // 2ⁿ from the integer in the low bits of `shifted` (n ∈ [−58, 0]).
    let n_int = (shifted.to_bits() as i64).wrapping_sub(ROUND.to_bits() as i64);
    let scale = f64::from_bits(((n_int + 1023) as u64) << 52);
    let em_y = scale * em_r + (scale - 1.0);
    let t = -em_y / (2.0 + em_y);
    t.copysign(x)
}

/// Errors building a network from given parameters.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum NetworkError {
    /// The network needs at least one input and one hidden unit.
    EmptyLayer {
        /// Inputs requested.
        inputs: usize,
        /// Hidden units requested.
        hidden: usize,
    },
    /// The parameter vector has the wrong length for the layer sizes.
    ParamCount {
        /// H·(R + 2) + 1 for the requested sizes.
        expected: usize,
        /// Length given.
        actual: usize,
    },
}

impl fmt::Display for NetworkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NetworkError::EmptyLayer { inputs, hidden } => {
                write!(
                    f,
                    "a network needs ≥ 1 input and ≥ 1 hidden unit (got {inputs} inputs, {hidden} hidden)"
                )
            }
            NetworkError::ParamCount { expected, actual } => {
                write!(f, "expected {expected} network parameters, got {actual}")
            }
        }
    }
}

impl std::error::Error for NetworkError {}

/// A one-hidden-layer perceptron, tanh hidden units and a linear output, in normalised units.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    /// Number of inputs R.
    pub inputs: usize,
    /// Number of hidden units H.
    pub hidden: usize,
    /// All parameters, laid out as described in the [module documentation](self).
    pub params: Vec<f64>,
}

impl Mlp {
    /// The parameter count H·(R + 2) + 1 of a network with `inputs` inputs and `hidden` hidden units.
    pub const fn param_count_for(inputs: usize, hidden: usize) -> usize {
        hidden * (inputs + 2) + 1
    }

    /// A network with every parameter zero (initialise it with [`crate::init::initialise`]).
    pub fn zeros(inputs: usize, hidden: usize) -> Result<Self, NetworkError> {
        Self::from_params(inputs, hidden, vec![0.0; Self::param_count_for(inputs, hidden)])
    }

    /// A network with the given parameters (layout as in the [module documentation](self)).
    pub fn from_params(inputs: usize, hidden: usize, params: Vec<f64>) -> Result<Self, NetworkError> {
        if inputs == 0 || hidden == 0 {
            return Err(NetworkError::EmptyLayer { inputs, hidden });
        }
        let expected = Self::param_count_for(inputs, hidden);
        if params.len() != expected {
            return Err(NetworkError::ParamCount {
                expected,
                actual: params.len(),
            });
        }
        Ok(Mlp {
            inputs,
            hidden,
            params,
        })
    }

    /// Number of parameters P = H·(R + 2) + 1.
    pub fn param_count(&self) -> usize {
        Self::param_count_for(self.inputs, self.hidden)
    }

    fn b1_offset(&self) -> usize {
        self.hidden * self.inputs
    }

    fn w2_offset(&self) -> usize {
        self.hidden * (self.inputs + 1)
    }

    /// Input weights, row-major H × R: `w1()[j * R + i]` connects input i to hidden unit j.
    pub fn w1(&self) -> &[f64] {
        &self.params[..self.b1_offset()]
    }

    /// Hidden biases (H).
    pub fn b1(&self) -> &[f64] {
        &self.params[self.b1_offset()..self.w2_offset()]
    }

    /// Output weights (H).
    pub fn w2(&self) -> &[f64] {
        &self.params[self.w2_offset()..self.w2_offset() + self.hidden]
    }

    /// Output bias.
    pub fn b2(&self) -> f64 {
        self.params[self.param_count() - 1]
    }

    /// Mutable views of the four blocks `(w1, b1, w2, b2)`.
    pub fn blocks_mut(&mut self) -> (&mut [f64], &mut [f64], &mut [f64], &mut f64) {
        let (h, r) = (self.hidden, self.inputs);
        let (w1, rest) = self.params.split_at_mut(h * r);
        let (b1, rest) = rest.split_at_mut(h);
        let (w2, rest) = rest.split_at_mut(h);
        (w1, b1, w2, &mut rest[0])
    }

    /// Hidden activations h = tanh(W1·x + b1) for one normalised input vector `x` (length R) into `h` (length H).
    pub fn hidden_into(&self, x: &[f64], h: &mut [f64]) {
        hidden_layer(&self.params, self.inputs, self.hidden, x, h);
    }

    /// Network output ŷ (normalised units) for one normalised input vector `x` (length R).
    ///
    /// # Panics
    /// If `x.len() != self.inputs`.
    pub fn forward(&self, x: &[f64]) -> f64 {
        assert_eq!(x.len(), self.inputs, "forward: input length");
        let w1 = self.w1();
        let b1 = self.b1();
        let w2 = self.w2();
        let mut y = self.b2();
        for j in 0..self.hidden {
            let row = &w1[j * self.inputs..(j + 1) * self.inputs];
            // Same order of operations as the trainer's passes, so the results are bit-identical.
            let mut z = b1[j];
            for (w, xi) in row.iter().zip(x) {
                z += w * xi;
            }
            y += w2[j] * tanh(z);
        }
        y
    }

    /// The Jacobian row ∂ŷ/∂params of one sample (SPEC §6.8), in normalised output units, written into `row`
    /// (length P, parameter layout); returns the output ŷ. Multiply by (t_max − t_min)/2 for rad.
    ///
    /// ∂ŷ/∂b2 = 1, ∂ŷ/∂w2 = h, ∂ŷ/∂b1 = w2 ⊙ (1 − h²), ∂ŷ/∂W1 = (w2 ⊙ (1 − h²))·xᵀ.
    ///
    /// # Panics
    /// If `x.len() != self.inputs` or `row.len() != self.param_count()`.
    pub fn jacobian_row(&self, x: &[f64], row: &mut [f64]) -> f64 {
        assert_eq!(x.len(), self.inputs, "jacobian_row: input length");
        assert_eq!(row.len(), self.param_count(), "jacobian_row: row length");
        let mut h = vec![0.0; self.hidden];
        self.hidden_into(x, &mut h);
        jacobian_row_from_hidden(&self.params, self.inputs, self.hidden, x, &h, 1.0, row)
    }
}

/// h = tanh(W1·x + b1) from a raw parameter vector (layout of [`Mlp`]).
#[inline]
pub(crate) fn hidden_layer(params: &[f64], inputs: usize, hidden: usize, x: &[f64], h: &mut [f64]) {
    let w1 = &params[..hidden * inputs];
    let b1 = &params[hidden * inputs..hidden * (inputs + 1)];
    for j in 0..hidden {
        let row = &w1[j * inputs..(j + 1) * inputs];
        let mut z = b1[j];
        for i in 0..inputs {
            z += row[i] * x[i];
        }
        h[j] = z;
    }
    for v in h[..hidden].iter_mut() {
        *v = tanh(*v);
    }
}

/// The Jacobian row of one sample times `scale`, from its hidden activations; returns ŷ (unscaled).
#[inline]
pub(crate) fn jacobian_row_from_hidden(
    params: &[f64],
    inputs: usize,
    hidden: usize,
    x: &[f64],
    h: &[f64],
    scale: f64,
    row: &mut [f64],
) -> f64 {
    let w2 = &params[hidden * (inputs + 1)..hidden * (inputs + 2)];
    let (row_w1, rest) = row.split_at_mut(hidden * inputs);
    let (row_b1, rest) = rest.split_at_mut(hidden);
    let (row_w2, rest) = rest.split_at_mut(hidden);
    let mut y = params[hidden * (inputs + 2)];
    for j in 0..hidden {
        let hj = h[j];
        y += w2[j] * hj;
        let d = scale * w2[j] * (1.0 - hj * hj);
        row_b1[j] = d;
        row_w2[j] = scale * hj;
        let r = &mut row_w1[j * inputs..(j + 1) * inputs];
        for i in 0..inputs {
            r[i] = d * x[i];
        }
    }
    rest[0] = scale;
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_net() -> Mlp {
        let params: Vec<f64> = (0..Mlp::param_count_for(3, 4))
            .map(|k| ((k as f64) * 0.37).sin())
            .collect();
        Mlp::from_params(3, 4, params).unwrap()
    }

    #[test]
    fn tanh_matches_std_within_a_few_ulp() {
        let mut worst = 0.0f64;
        for k in -400_000..=400_000 {
            let x = k as f64 * 5e-5 + 1e-7;
            let rel = (tanh(x) - x.tanh()).abs() / x.tanh().abs();
            worst = worst.max(rel);
        }
        for x in [1e-300, 1e-20, 1e-8, 19.0, 25.0, 1e10, f64::INFINITY] {
            assert!((tanh(x) - x.tanh()).abs() <= 4.0 * f64::EPSILON * x.tanh(), "{x}");
            assert_eq!(tanh(-x), -tanh(x));
        }
        assert_eq!(tanh(0.0), 0.0);
        assert!(worst < 4.0 * f64::EPSILON, "worst relative error {worst}");
    }

    #[test]
    fn param_count_matches_spec_table() {
        // SPEC §6.2: 211, 121, 91 and 121 parameters for R = 12, 6, 4, 6 with H = 15.
        assert_eq!(Mlp::param_count_for(12, 15), 211);
        assert_eq!(Mlp::param_count_for(6, 15), 121);
        assert_eq!(Mlp::param_count_for(4, 15), 91);
    }

    #[test]
    fn blocks_follow_documented_layout() {
        let net = sample_net();
        assert_eq!(net.w1(), &net.params[0..12]);
        assert_eq!(net.b1(), &net.params[12..16]);
        assert_eq!(net.w2(), &net.params[16..20]);
        assert_eq!(net.b2(), net.params[20]);
    }

    #[test]
    fn forward_matches_hand_computation() {
        let net = Mlp::from_params(1, 2, vec![0.5, -1.0, 0.1, 0.2, 2.0, 3.0, -0.5]).unwrap();
        let x = 0.8;
        let expected = -0.5 + 2.0 * (0.5 * x + 0.1f64).tanh() + 3.0 * (-x + 0.2f64).tanh();
        assert!((net.forward(&[x]) - expected).abs() < 1e-15);
    }

    #[test]
    fn jacobian_row_matches_central_differences() {
        let net = sample_net();
        let x = [0.3, -0.7, 0.9];
        let mut row = vec![0.0; net.param_count()];
        let y = net.jacobian_row(&x, &mut row);
        assert!((y - net.forward(&x)).abs() < 1e-15);
        let step = 1e-5;
        for (k, &analytic) in row.iter().enumerate() {
            let mut plus = net.clone();
            plus.params[k] += step;
            let mut minus = net.clone();
            minus.params[k] -= step;
            let fd = (plus.forward(&x) - minus.forward(&x)) / (2.0 * step);
            let rel = (fd - analytic).abs() / analytic.abs().max(1e-3);
            assert!(
                rel < 1e-6,
                "parameter {k}: backprop {analytic} vs finite difference {fd}"
            );
        }
    }

    #[test]
    fn wrong_param_count_is_an_error() {
        assert_eq!(
            Mlp::from_params(2, 3, vec![0.0; 5]),
            Err(NetworkError::ParamCount {
                expected: 13,
                actual: 5
            })
        );
        assert!(matches!(Mlp::zeros(0, 3), Err(NetworkError::EmptyLayer { .. })));
    }
}
