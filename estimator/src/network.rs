//! The insideOut network (SPEC §6.2–§6.3) in fixed-size storage: mapminmax input scaling, one tanh hidden layer,
//! a linear output and the reverse mapminmax of the output to radians.
//!
//! # Evaluation order (fixed; a firmware test relies on it)
//!
//! For a network with R inputs and H hidden units, [`Network::estimate`] computes, in f32 and in exactly this order:
//!
//! 1. for each input i = 0 … R−1: x̃ᵢ = (xᵢ − minᵢ) · gainᵢ − 1, where gainᵢ = 2 / (maxᵢ − minᵢ) was computed once,
//!    in f32, when the network was loaded (mapminmax to \[−1, 1\], SPEC §6.3);
//! 2. for each hidden unit j = 0 … H−1: aⱼ = b1ⱼ, then aⱼ = aⱼ + W1ⱼᵢ · x̃ᵢ for i = 0 … R−1, then hⱼ = tanh(aⱼ);
//! 3. ŷ = b2, then ŷ = ŷ + w2ⱼ · hⱼ for j = 0 … H−1;
//! 4. y = (ŷ + 1) · half + t_min, where half = (t_max − t_min) · 0.5 was computed once at load (SPEC §6.8).
//!
//! Every step is a plain IEEE-754 multiply or add, rounded to f32 each time. `mul_add` (FMA) is **not** used, and
//! Rust never contracts `a * b + c` into an FMA by itself (Cortex-M4's `VMLA` rounds the product first, so it gives
//! the same bits). The tanh is [`crate::math::tanh`], the rational approximation, in every build: plain Rust, so
//! a blob gives the same bits on the host and on a Cortex-M4F (provided the FPU's flush-to-zero mode stays off, its
//! reset default). A build for bare-metal hard-float Arm runs steps 2–3 of a 6-input network in a hand-written loop (private module `m4`) that performs
//! exactly these operations in this order; the HIL tests compare it with the host bit for bit.

use crate::error::{BlobError, EstimateError};
use crate::math;
use crate::validate::{finite, range_gain};

/// The default extrapolation margin: an input more than 5 % of its babbled range beyond either end is flagged.
pub const DEFAULT_EXTRAPOLATION_MARGIN: f32 = 0.05;

/// One joint-angle estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The estimated joint angle x1 (rad, absolute: π is upright; SPEC §1.2).
    pub joint_angle_rad: f32,
    /// Some input lies outside the babbled (mapminmax) range by more than the network's extrapolation margin. The
    /// estimate is still given, but the paper shows errors grow there.
    pub extrapolating: bool,
}

/// A borrowed, size-unlimited view of a network's weights, as the trainer holds them (MATLAB's layout).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetworkWeights<'a> {
    /// Number of inputs R.
    pub inputs: usize,
    /// Number of hidden units H.
    pub hidden: usize,
    /// mapminmax lower bound of each input, over the whole babbling set (R values; SPEC §6.3).
    pub input_min: &'a [f32],
    /// mapminmax upper bound of each input (R values).
    pub input_max: &'a [f32],
    /// mapminmax lower bound of the target joint angle (rad).
    pub target_min_rad: f32,
    /// mapminmax upper bound of the target joint angle (rad).
    pub target_max_rad: f32,
    /// Input weights, H × R, row-major: `w1[j * inputs + i]` weighs input i into hidden unit j (MATLAB `IW{1,1}`).
    pub w1: &'a [f32],
    /// Hidden biases (H values; `b{1}`).
    pub b1: &'a [f32],
    /// Output weights (H values; `LW{2,1}`).
    pub w2: &'a [f32],
    /// Output bias (`b{2}`).
    pub b2: f32,
}

impl NetworkWeights<'_> {
    /// Checks what every network must satisfy, whatever the storage: R ≥ 1, H ≥ 1, array lengths matching R and H,
    /// every value finite, every range non-empty (min < max).
    pub fn validate(&self) -> Result<(), BlobError> {
        let (r, h) = (self.inputs, self.hidden);
        let dim = |field, expected: usize, found: usize| {
            if expected == found {
                Ok(())
            } else {
                Err(BlobError::DimensionMismatch {
                    field,
                    expected,
                    found,
                })
            }
        };
        if r == 0 {
            return Err(BlobError::DimensionMismatch {
                field: "inputs",
                expected: 1,
                found: 0,
            });
        }
        if h == 0 {
            return Err(BlobError::DimensionMismatch {
                field: "hidden",
                expected: 1,
                found: 0,
            });
        }
        dim("input_min", r, self.input_min.len())?;
        dim("input_max", r, self.input_max.len())?;
        let w1_len = r.checked_mul(h).ok_or(BlobError::DimensionMismatch {
            field: "w1",
            expected: usize::MAX,
            found: self.w1.len(),
        })?;
        dim("w1", w1_len, self.w1.len())?;
        dim("b1", h, self.b1.len())?;
        dim("w2", h, self.w2.len())?;
        for (i, (&min, &max)) in self.input_min.iter().zip(self.input_max).enumerate() {
            finite("input_min", i, min)?;
            finite("input_max", i, max)?;
            range_gain("input_range", i, min, max)?;
        }
        finite("target_min_rad", 0, self.target_min_rad)?;
        finite("target_max_rad", 0, self.target_max_rad)?;
        range_gain("target_range", 0, self.target_min_rad, self.target_max_rad)?;
        for (field, values) in [("w1", self.w1), ("b1", self.b1), ("w2", self.w2)] {
            for (i, &v) in values.iter().enumerate() {
                finite(field, i, v)?;
            }
        }
        finite("b2", 0, self.b2)?;
        Ok(())
    }
}

/// The network in fixed storage for up to `MAX_INPUTS` inputs and `MAX_HIDDEN` hidden units (f32).
///
/// The defaults (6, 32) hold any bio-inspired network of up to 32 hidden units; one that does not fit is refused
/// ([`BlobError::TooLarge`]) by [`Network::from_weights`] and [`crate::blob::decode`]. The storage is
/// `4 · (MAX_HIDDEN · (MAX_INPUTS + 2) + 3 · MAX_INPUTS)` bytes of weights plus a few words; see `README.md`.
/// Unused capacity is zero. See the module documentation for the exact evaluation order.
#[derive(Debug, Clone, PartialEq)]
pub struct Network<const MAX_INPUTS: usize = 6, const MAX_HIDDEN: usize = 32> {
    pub(crate) inputs: usize,
    pub(crate) hidden: usize,
    pub(crate) input_min: [f32; MAX_INPUTS],
    pub(crate) input_max: [f32; MAX_INPUTS],
    /// 2 / (max − min) per input.
    pub(crate) input_gain: [f32; MAX_INPUTS],
    pub(crate) target_min_rad: f32,
    pub(crate) target_max_rad: f32,
    /// (t_max − t_min) · 0.5.
    pub(crate) target_half_range_rad: f32,
    /// Input weights, in this target's layout.
    w1: W1<MAX_INPUTS, MAX_HIDDEN>,
    pub(crate) b1: [f32; MAX_HIDDEN],
    pub(crate) w2: [f32; MAX_HIDDEN],
    pub(crate) b2: f32,
    pub(crate) extrapolation_margin: f32,
    /// 1 + 2·margin: the largest |x̃| that is not extrapolating.
    pub(crate) extrapolation_limit: f32,
}

// The input weights W1 as this target stores them: unit-major on 32-bit Arm, where `Network::forward_unrolled`
// visits the units one by one, input-major elsewhere, where `Network::forward_vectorised` works across units. Both
// give the same bits: only the loop nest differs, never the order of the operations within one unit or within the
// output sum.
#[cfg(target_arch = "arm")]
type W1<const MI: usize, const MH: usize> = UnitMajor<MI, MH>;
#[cfg(not(target_arch = "arm"))]
type W1<const MI: usize, const MH: usize> = InputMajor<MI, MH>;

/// W1 unit-major: `self.0[j][i]` weighs input i into hidden unit j, so one unit's weights are consecutive and load
/// as one block (`VLDM`).
// Both layouts compile on every target (the tests compare them on the host); each target uses one.
#[allow(dead_code)]
#[derive(Debug, Clone, PartialEq)]
struct UnitMajor<const MI: usize, const MH: usize>([[f32; MI]; MH]);

/// W1 input-major: `self.0[i][j]` weighs input i into hidden unit j, so the host vectorises across hidden units
/// while each unit still sums its inputs in order i = 0, 1, …
#[allow(dead_code)]
#[derive(Debug, Clone, PartialEq)]
struct InputMajor<const MI: usize, const MH: usize>([[f32; MH]; MI]);

// The two layouts' methods have the same names and meanings; `j` is a hidden unit, `i` an input.
#[allow(dead_code)]
impl<const MI: usize, const MH: usize> UnitMajor<MI, MH> {
    /// Whether [`Network::estimate_with_tanh`] takes the unit-outer nest.
    const UNIT_MAJOR: bool = true;
    const ZERO: Self = UnitMajor([[0.0; MI]; MH]);

    /// Zeroes every weight in place (no temporary copy).
    #[inline(always)]
    fn clear(&mut self) {
        for row in self.0.iter_mut() {
            *row = [0.0; MI];
        }
    }

    #[inline(always)]
    fn get(&self, j: usize, i: usize) -> Option<&f32> {
        self.0.get(j).and_then(|row| row.get(i))
    }

    #[inline(always)]
    fn get_mut(&mut self, j: usize, i: usize) -> Option<&mut f32> {
        self.0.get_mut(j).and_then(|row| row.get_mut(i))
    }

    /// Hidden unit j's first `R` input weights (j < `MH`, R ≤ `MI`: the caller's bounds), as one block: a single
    /// `VLDM` on the Cortex-M4.
    #[inline(always)]
    fn unit<const R: usize>(&self, j: usize) -> [f32; R] {
        let mut w = [0.0_f32; R];
        if let Some(row) = self.0.get(j).and_then(|row| row.first_chunk::<R>()) {
            w = *row;
        }
        w
    }

    /// `act[j] += W1ⱼᵢ · scaled[i]` for units j < `h`, each over inputs i = 0 … `r`−1 in order.
    #[inline(always)]
    fn accumulate(&self, act: &mut [f32; MH], scaled: &[f32; MI], r: usize, h: usize) {
        for (a, row) in act.iter_mut().zip(&self.0).take(h) {
            for (&w, &x) in row.iter().zip(scaled).take(r) {
                *a += w * x;
            }
        }
    }
}

#[allow(dead_code)]
impl<const MI: usize, const MH: usize> InputMajor<MI, MH> {
    /// Whether [`Network::estimate_with_tanh`] takes the unit-outer nest.
    const UNIT_MAJOR: bool = false;
    const ZERO: Self = InputMajor([[0.0; MH]; MI]);

    /// Zeroes every weight in place (no temporary copy).
    #[inline(always)]
    fn clear(&mut self) {
        for column in self.0.iter_mut() {
            *column = [0.0; MH];
        }
    }

    #[inline(always)]
    fn get(&self, j: usize, i: usize) -> Option<&f32> {
        self.0.get(i).and_then(|column| column.get(j))
    }

    #[inline(always)]
    fn get_mut(&mut self, j: usize, i: usize) -> Option<&mut f32> {
        self.0.get_mut(i).and_then(|column| column.get_mut(j))
    }

    /// Hidden unit j's first `R` input weights (j < `MH`, R ≤ `MI`: the caller's bounds), gathered.
    #[inline(always)]
    fn unit<const R: usize>(&self, j: usize) -> [f32; R] {
        let mut w = [0.0_f32; R];
        for (slot, column) in w.iter_mut().zip(&self.0) {
            *slot = column.get(j).copied().unwrap_or(0.0);
        }
        w
    }

    /// `act[j] += W1ⱼᵢ · scaled[i]` for units j < `h`, each over inputs i = 0 … `r`−1 in order: input-outer, so it
    /// vectorises across units.
    #[inline(always)]
    fn accumulate(&self, act: &mut [f32; MH], scaled: &[f32; MI], r: usize, h: usize) {
        for (column, &x) in self.0.iter().zip(scaled).take(r) {
            for (a, &w) in act.iter_mut().zip(column).take(h) {
                *a += w * x;
            }
        }
    }
}

impl<const MAX_INPUTS: usize, const MAX_HIDDEN: usize> Network<MAX_INPUTS, MAX_HIDDEN> {
    /// All zeros, R = H = 0 (not a usable network: only a start for filling in).
    pub(crate) const fn zeroed() -> Self {
        Network {
            inputs: 0,
            hidden: 0,
            input_min: [0.0; MAX_INPUTS],
            input_max: [0.0; MAX_INPUTS],
            input_gain: [0.0; MAX_INPUTS],
            target_min_rad: 0.0,
            target_max_rad: 0.0,
            target_half_range_rad: 0.0,
            w1: W1::ZERO,
            b1: [0.0; MAX_HIDDEN],
            w2: [0.0; MAX_HIDDEN],
            b2: 0.0,
            extrapolation_margin: DEFAULT_EXTRAPOLATION_MARGIN,
            extrapolation_limit: 1.0 + 2.0 * DEFAULT_EXTRAPOLATION_MARGIN,
        }
    }

    /// Writes the empty network of [`Network::zeroed`] into `slot` field by field, so that no network-sized
    /// temporary is built on the stack (what `slot.write(Network::zeroed())` costs a firmware compiled for size).
    ///
    /// # Safety
    /// `slot` must be valid for writes of one `Network` and properly aligned.
    #[allow(unsafe_code)]
    pub(crate) unsafe fn write_zeroed(slot: *mut Self) {
        // SAFETY (the caller's slot): every field is an integer, an f32 or an array of them, for which all-zero
        // bytes are a valid value (0, 0.0); the two non-zero fields are then written in place.
        unsafe {
            core::ptr::write_bytes(slot, 0, 1);
            core::ptr::addr_of_mut!((*slot).extrapolation_margin).write(DEFAULT_EXTRAPOLATION_MARGIN);
            core::ptr::addr_of_mut!((*slot).extrapolation_limit)
                .write(1.0 + 2.0 * DEFAULT_EXTRAPOLATION_MARGIN);
        }
    }

    /// Resets to the empty network of [`Network::zeroed`] in place (no temporary copy).
    pub(crate) fn clear(&mut self) {
        self.inputs = 0;
        self.hidden = 0;
        self.input_min = [0.0; MAX_INPUTS];
        self.input_max = [0.0; MAX_INPUTS];
        self.input_gain = [0.0; MAX_INPUTS];
        self.target_min_rad = 0.0;
        self.target_max_rad = 0.0;
        self.target_half_range_rad = 0.0;
        self.w1.clear();
        self.b1 = [0.0; MAX_HIDDEN];
        self.w2 = [0.0; MAX_HIDDEN];
        self.b2 = 0.0;
    }

    /// [`BlobError::TooLarge`] unless an `inputs`-`hidden`-1 network fits this storage.
    pub(crate) fn check_capacity(inputs: usize, hidden: usize) -> Result<(), BlobError> {
        if inputs > MAX_INPUTS || hidden > MAX_HIDDEN {
            return Err(BlobError::TooLarge {
                inputs,
                hidden,
                max_inputs: MAX_INPUTS,
                max_hidden: MAX_HIDDEN,
            });
        }
        Ok(())
    }

    /// Sets the target range and derived values; [`BlobError::InvalidRange`] if it is empty.
    pub(crate) fn set_target_range(&mut self, min_rad: f32, max_rad: f32) -> Result<(), BlobError> {
        finite("target_min_rad", 0, min_rad)?;
        finite("target_max_rad", 0, max_rad)?;
        range_gain("target_range", 0, min_rad, max_rad)?;
        let half = (max_rad - min_rad) * 0.5;
        self.target_min_rad = min_rad;
        self.target_max_rad = max_rad;
        self.target_half_range_rad = half;
        Ok(())
    }

    /// Sets input i's range (already checked finite); [`BlobError::InvalidRange`] if it is empty.
    pub(crate) fn set_input_range(&mut self, i: usize, min: f32, max: f32) -> Result<(), BlobError> {
        let gain = range_gain("input_range", i, min, max)?;
        if let (Some(lo), Some(hi), Some(g)) = (
            self.input_min.get_mut(i),
            self.input_max.get_mut(i),
            self.input_gain.get_mut(i),
        ) {
            *lo = min;
            *hi = max;
            *g = gain;
        }
        Ok(())
    }

    /// Copies a network of any size into this storage; refuses one that is invalid ([`NetworkWeights::validate`])
    /// or does not fit ([`BlobError::TooLarge`]).
    pub fn from_weights(weights: &NetworkWeights<'_>) -> Result<Self, BlobError> {
        Self::check_capacity(weights.inputs, weights.hidden)?;
        weights.validate()?;
        let mut net = Self::zeroed();
        net.inputs = weights.inputs;
        net.hidden = weights.hidden;
        for (i, (&min, &max)) in weights.input_min.iter().zip(weights.input_max).enumerate() {
            net.set_input_range(i, min, max)?;
        }
        net.set_target_range(weights.target_min_rad, weights.target_max_rad)?;
        for (j, source) in weights.w1.chunks(weights.inputs.max(1)).enumerate() {
            for (i, &v) in source.iter().enumerate() {
                net.set_w1(j, i, v);
            }
        }
        for (b, &v) in net.b1.iter_mut().zip(weights.b1) {
            *b = v;
        }
        for (w, &v) in net.w2.iter_mut().zip(weights.w2) {
            *w = v;
        }
        net.b2 = weights.b2;
        Ok(net)
    }

    /// Number of inputs R.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// Number of hidden units H.
    pub fn hidden(&self) -> usize {
        self.hidden
    }

    /// mapminmax lower bounds of the inputs (R values).
    pub fn input_min(&self) -> &[f32] {
        self.input_min.get(..self.inputs).unwrap_or(&[])
    }

    /// mapminmax upper bounds of the inputs (R values).
    pub fn input_max(&self) -> &[f32] {
        self.input_max.get(..self.inputs).unwrap_or(&[])
    }

    /// mapminmax range of the target joint angle, (min, max) in rad.
    pub fn target_range_rad(&self) -> (f32, f32) {
        (self.target_min_rad, self.target_max_rad)
    }

    /// Sets the weight of input i into hidden unit j (ignored outside the storage).
    pub(crate) fn set_w1(&mut self, j: usize, i: usize, v: f32) {
        if let Some(slot) = self.w1.get_mut(j, i) {
            *slot = v;
        }
    }

    /// The weight of input i into hidden unit j (MATLAB `IW{1,1}(j, i)`), or `None` if j ≥ H or i ≥ R.
    pub fn w1(&self, j: usize, i: usize) -> Option<f32> {
        if j >= self.hidden || i >= self.inputs {
            return None;
        }
        self.w1.get(j, i).copied()
    }

    /// Hidden unit j's input weights (R values, a copy), or `None` if j ≥ H.
    pub fn w1_row(&self, j: usize) -> Option<heapless::Vec<f32, MAX_INPUTS>> {
        if j >= self.hidden {
            return None;
        }
        Some((0..self.inputs).filter_map(|i| self.w1(j, i)).collect())
    }

    /// Hidden biases (H values).
    pub fn b1(&self) -> &[f32] {
        self.b1.get(..self.hidden).unwrap_or(&[])
    }

    /// Output weights (H values).
    pub fn w2(&self) -> &[f32] {
        self.w2.get(..self.hidden).unwrap_or(&[])
    }

    /// Output bias.
    pub fn b2(&self) -> f32 {
        self.b2
    }

    /// The extrapolation margin, as a fraction of each input's babbled range (default
    /// [`DEFAULT_EXTRAPOLATION_MARGIN`]).
    pub fn extrapolation_margin(&self) -> f32 {
        self.extrapolation_margin
    }

    /// The same network flagging inputs more than `margin` × (max − min) beyond their babbled range. A negative or
    /// NaN margin counts as 0 (flag anything outside the range); an infinite one never flags.
    pub fn with_extrapolation_margin(mut self, margin: f32) -> Self {
        let margin = if margin >= 0.0 { margin } else { 0.0 };
        self.extrapolation_margin = margin;
        self.extrapolation_limit = 1.0 + 2.0 * margin;
        self
    }

    /// The most the estimate can move (rad) if every tanh is off by at most `tanh_abs_error`:
    /// ε · Σⱼ|w2ⱼ| · (t_max − t_min)/2. With [`crate::math::TANH_MAX_ABS_ERROR`] it bounds what the network's tanh costs.
    pub fn tanh_error_bound_rad(&self, tanh_abs_error: f32) -> f32 {
        let sum: f32 = self.w2().iter().map(|w| if *w < 0.0 { -*w } else { *w }).sum();
        tanh_abs_error * sum * self.target_half_range_rad
    }

    /// Estimates the joint angle from R input values in the sensory set's order ([`crate::SensorySet::signals`]).
    ///
    /// Errors: [`EstimateError::WrongInputCount`] if `inputs.len()` ≠ R, [`EstimateError::NonFiniteInput`] for a
    /// NaN or infinite input, [`EstimateError::NonFiniteOutput`] if finite but absurd inputs overflow.
    #[inline]
    pub fn estimate(&self, inputs: &[f32]) -> Result<Estimate, EstimateError> {
        // A build for a bare-metal hard-float Arm core takes the hand-scheduled loop of `m4` for the
        // bio-inspired storage (6 inputs): the same operations in the same order, so the same bits.
        #[cfg(m4_kernel)]
        if let (6, Some(inputs)) = (self.inputs, inputs.first_chunk::<6>()) {
            let mut scaled = [0.0_f32; 6];
            let extrapolating = self.scale_into(inputs, &mut scaled)?;
            let h = self.hidden;
            let w1 = &self.w1.0;
            if let Some(out) = crate::m4::hidden_and_output(w1, &self.b1, &self.w2, h, &scaled, self.b2) {
                return self.finish(out, extrapolating);
            }
        }
        self.estimate_with_tanh(inputs, math::tanh)
    }

    /// [`Network::estimate`] for a network of exactly `R` inputs, with the choice among the input counts' loops made
    /// at compile time: what a firmware built for one sensory set runs, without the code for the others. The same
    /// bits as [`Network::estimate`]; [`EstimateError::WrongInputCount`] unless the network and `inputs` both have
    /// `R` inputs.
    #[inline]
    pub fn estimate_exact<const R: usize>(&self, inputs: &[f32]) -> Result<Estimate, EstimateError> {
        let Some(exact) = inputs
            .first_chunk::<R>()
            .filter(|_| inputs.len() == R && self.inputs == R)
        else {
            return Err(EstimateError::WrongInputCount {
                expected: self.inputs,
                found: inputs.len(),
            });
        };
        #[cfg(m4_kernel)]
        if let (6, Some(inputs)) = (R, exact.first_chunk::<6>()) {
            let mut scaled = [0.0_f32; 6];
            let extrapolating = self.scale_into(inputs, &mut scaled)?;
            if let Some(out) =
                crate::m4::hidden_and_output(&self.w1.0, &self.b1, &self.w2, self.hidden, &scaled, self.b2)
            {
                return self.finish(out, extrapolating);
            }
        }
        let (out, extrapolating) = if W1::<MAX_INPUTS, MAX_HIDDEN>::UNIT_MAJOR {
            self.forward_fixed::<R>(exact, &math::tanh)?
        } else {
            self.forward_vectorised(exact, &math::tanh)?
        };
        self.finish(out, extrapolating)
    }

    /// [`Network::estimate`] with a caller-chosen tanh (e.g. [`crate::math::tanh_libm`] instead of the network's
    /// [`crate::math::tanh`]), for benchmarks and accuracy studies. Same evaluation order.
    #[inline]
    pub fn estimate_with_tanh(
        &self,
        inputs: &[f32],
        tanh: impl Fn(f32) -> f32,
    ) -> Result<Estimate, EstimateError> {
        let r = self.inputs;
        if inputs.len() != r {
            return Err(EstimateError::WrongInputCount {
                expected: r,
                found: inputs.len(),
            });
        }
        // Steps 1–3 in the loop nest that suits this target's W1 layout (see `W1`).
        let (out, extrapolating) = if W1::<MAX_INPUTS, MAX_HIDDEN>::UNIT_MAJOR {
            self.forward_unrolled(inputs, &tanh)?
        } else {
            self.forward_vectorised(inputs, &tanh)?
        };
        self.finish(out, extrapolating)
    }

    /// Step 4: reverse mapminmax of ŷ to rad (SPEC §6.8); [`EstimateError::NonFiniteOutput`] if it overflowed.
    #[inline(always)]
    fn finish(&self, out: f32, extrapolating: bool) -> Result<Estimate, EstimateError> {
        let joint_angle_rad = (out + 1.0) * self.target_half_range_rad + self.target_min_rad;
        if !joint_angle_rad.is_finite() {
            return Err(EstimateError::NonFiniteOutput);
        }
        Ok(Estimate {
            joint_angle_rad,
            extrapolating,
        })
    }

    /// Steps 1–3 unit-outer, unrolled for the sensory sets' input counts (12, 6, 4) and through
    /// [`Network::forward_any`] for any other (the caller has checked `inputs.len()` = `self.inputs`). Returns
    /// (ŷ, extrapolating).
    #[inline]
    fn forward_unrolled(
        &self,
        inputs: &[f32],
        tanh: &impl Fn(f32) -> f32,
    ) -> Result<(f32, bool), EstimateError> {
        match self.inputs {
            4 => self.forward_fixed::<4>(inputs, tanh),
            6 => self.forward_fixed::<6>(inputs, tanh),
            12 => self.forward_fixed::<12>(inputs, tanh),
            _ => self.forward_any(inputs, tanh),
        }
    }

    /// Step 1: mapminmax to \[−1, 1\] (SPEC §6.3) of `inputs` into `scaled` (as many as both hold). Returns
    /// whether some input lies beyond the extrapolation margin, or [`EstimateError::NonFiniteInput`] for the first
    /// non-finite one. The common case costs one comparison per input: only when some |x̃| is not within the limit
    /// (which a NaN or infinite input also fails) does [`Network::outside_range`] look at the inputs again.
    #[inline(always)]
    fn scale_into(&self, inputs: &[f32], scaled: &mut [f32]) -> Result<bool, EstimateError> {
        let mut within = true;
        for ((slot, &x), (&min, &gain)) in scaled
            .iter_mut()
            .zip(inputs)
            .zip(self.input_min.iter().zip(&self.input_gain))
        {
            let v = (x - min) * gain - 1.0;
            within &= v.abs() <= self.extrapolation_limit;
            *slot = v;
        }
        if within {
            Ok(false)
        } else {
            Self::outside_range(inputs)
        }
    }

    /// Some scaled input was not within the limit: [`EstimateError::NonFiniteInput`] for the first non-finite
    /// input, else `Ok(true)` (extrapolating; a finite input so large that x̃ overflows counts as one).
    #[cold]
    #[inline(never)]
    fn outside_range(inputs: &[f32]) -> Result<bool, EstimateError> {
        for (index, x) in inputs.iter().enumerate() {
            if !x.is_finite() {
                return Err(EstimateError::NonFiniteInput { index });
            }
        }
        Ok(true)
    }

    /// Steps 1–3 input-outer: each step over the inputs updates every hidden unit's accumulator, so the host
    /// vectorises across units while each unit still sums its inputs in order i = 0 … R−1 (the caller has checked
    /// `inputs.len()` = `self.inputs`). Returns (ŷ, extrapolating).
    #[inline]
    fn forward_vectorised(
        &self,
        inputs: &[f32],
        tanh: &impl Fn(f32) -> f32,
    ) -> Result<(f32, bool), EstimateError> {
        let r = self.inputs;
        let mut scaled = [0.0_f32; MAX_INPUTS];
        let extrapolating = self.scale_into(inputs, &mut scaled)?;
        // Step 2: tanh hidden layer (SPEC §6.2).
        let h = self.hidden;
        let mut act = self.b1;
        self.w1.accumulate(&mut act, &scaled, r, h);
        for a in act.iter_mut().take(h) {
            *a = tanh(*a);
        }
        // Step 3: linear output, units in order j = 0 … H−1.
        let mut out = self.b2;
        for (&hj, &w2) in act.iter().zip(&self.w2).take(h) {
            out += w2 * hj;
        }
        Ok((out, extrapolating))
    }

    /// Steps 1–3 for exactly `R` inputs (`inputs.len()` = R = `self.inputs`, checked by the caller): the input
    /// loops are unrolled and the scaled inputs stay in registers. Hidden units are visited in order j = 0 … H−1,
    /// each accumulating into its own register (b1ⱼ, then + W1ⱼᵢ·x̃ᵢ for i = 0 … R−1), then tanh, then added to
    /// the output sum; so nothing is stored per unit and nothing depends on the capacity `MAX_HIDDEN`. Returns
    /// (ŷ, extrapolating).
    #[inline]
    // Indices, not iterators: j indexes three arrays and i two, and the iterator form compiles to a far longer loop
    // on the Cortex-M4.
    #[allow(clippy::needless_range_loop)]
    fn forward_fixed<const R: usize>(
        &self,
        inputs: &[f32],
        tanh: &impl Fn(f32) -> f32,
    ) -> Result<(f32, bool), EstimateError> {
        let (Some(inputs), true) = (inputs.first_chunk::<R>(), R <= MAX_INPUTS) else {
            // R > MAX_INPUTS: this instantiation is never reached (the storage cannot hold R inputs).
            return self.forward_any(inputs, tanh);
        };
        let mut scaled = [0.0_f32; R];
        let extrapolating = self.scale_into(inputs, &mut scaled)?;
        // Steps 2 and 3: tanh hidden layer (SPEC §6.2) and linear output, units in order j = 0 … H−1.
        let h = self.hidden.min(MAX_HIDDEN);
        let mut out = self.b2;
        // Plain indices: j < h ≤ MAX_HIDDEN and i < R, so the compiler drops every bounds check.
        for j in 0..h {
            let w = self.w1.unit::<R>(j);
            let mut a = self.b1[j];
            for i in 0..R {
                a += w[i] * scaled[i];
            }
            out += self.w2[j] * tanh(a);
        }
        Ok((out, extrapolating))
    }

    /// Steps 1–3 for any input count (the caller has checked `inputs.len()` = `self.inputs`); the same order as
    /// [`Network::forward_fixed`]. Returns (ŷ, extrapolating).
    fn forward_any(&self, inputs: &[f32], tanh: &impl Fn(f32) -> f32) -> Result<(f32, bool), EstimateError> {
        let mut scaled = [0.0_f32; MAX_INPUTS];
        let extrapolating = self.scale_into(inputs, &mut scaled)?;
        // Steps 2 and 3, units in order j = 0 … H−1, each summing its inputs in order i = 0 … R−1.
        let r = self.inputs.min(MAX_INPUTS);
        let h = self.hidden.min(MAX_HIDDEN);
        let mut out = self.b2;
        for ((j, &b1), &w2) in self.b1.iter().enumerate().take(h).zip(&self.w2) {
            let mut a = b1;
            for (i, &x) in scaled.iter().enumerate().take(r) {
                a += self.w1(j, i).unwrap_or(0.0) * x;
            }
            out += w2 * tanh(a);
        }
        Ok((out, extrapolating))
    }
}

#[cfg(test)]
mod tests;
