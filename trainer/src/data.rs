//! Training data: mapminmax normalisation (SPEC §6.3) and the seeded per-sample 70/15/15 split (SPEC §6.4).

use std::fmt;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Errors in the data handed to [`TrainingData::new`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum DataError {
    /// No input signal was given.
    NoInputs,
    /// No sample was given.
    Empty,
    /// Too few samples for a non-empty training, validation and test set.
    TooFewSamples {
        /// Samples given.
        samples: usize,
        /// Least number accepted.
        minimum: usize,
    },
    /// An input signal's length differs from the target's.
    LengthMismatch {
        /// Index of the input signal.
        input: usize,
        /// Its length.
        len: usize,
        /// The target's length.
        expected: usize,
    },
    /// An input value is NaN or infinite.
    NonFiniteInput {
        /// Index of the input signal.
        input: usize,
        /// Index of the sample.
        sample: usize,
        /// The value.
        value: f64,
    },
    /// A target value is NaN or infinite.
    NonFiniteTarget {
        /// Index of the sample.
        sample: usize,
        /// The value.
        value: f64,
    },
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DataError::NoInputs => write!(f, "training data has no input signal"),
            DataError::Empty => write!(f, "training data has no samples"),
            DataError::TooFewSamples { samples, minimum } => {
                write!(
                    f,
                    "training data has {samples} samples; at least {minimum} are needed for a 70/15/15 split"
                )
            }
            DataError::LengthMismatch { input, len, expected } => {
                write!(f, "input {input} has {len} samples but the target has {expected}")
            }
            DataError::NonFiniteInput { input, sample, value } => {
                write!(f, "input {input} is not finite at sample {sample} ({value})")
            }
            DataError::NonFiniteTarget { sample, value } => {
                write!(f, "target angle is not finite at sample {sample} ({value})")
            }
        }
    }
}

impl std::error::Error for DataError {}

/// mapminmax of one row (SPEC §6.3): y = 2(x − x_min)/(x_max − x_min) − 1.
///
/// A constant row (x_max = x_min) cannot be scaled by its range; it then uses gain 1 instead:
/// y = x − x_min − 1, so the training value maps to −1 and other values keep their offset from it; nothing is
/// divided by zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapMinMax {
    /// Smallest value of the fitted row.
    pub min: f64,
    /// Largest value of the fitted row.
    pub max: f64,
}

impl MapMinMax {
    /// Fits the map on all `values` (finite, non-empty; otherwise the map is meaningless).
    pub fn fit(values: &[f64]) -> Self {
        let mut min = f64::INFINITY;
        let mut max = f64::NEG_INFINITY;
        for &v in values {
            min = min.min(v);
            max = max.max(v);
        }
        MapMinMax { min, max }
    }

    /// dy/dx: 2/(x_max − x_min), or 1 for a constant row.
    pub fn gain(&self) -> f64 {
        let range = self.max - self.min;
        if range > 0.0 {
            2.0 / range
        } else {
            1.0
        }
    }

    /// Physical units per normalised unit, 1/[`gain`](Self::gain): (x_max − x_min)/2, or 1 for a constant row.
    pub fn half_range(&self) -> f64 {
        let range = self.max - self.min;
        if range > 0.0 {
            range / 2.0
        } else {
            1.0
        }
    }

    /// Physical value → normalised value.
    pub fn apply(&self, x: f64) -> f64 {
        (x - self.min) * self.gain() - 1.0
    }

    /// Normalised value → physical value.
    pub fn reverse(&self, y: f64) -> f64 {
        (y + 1.0) * self.half_range() + self.min
    }
}

/// Sample indices of the three sets (SPEC §6.4), each sorted ascending.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Split {
    /// Training samples (the rest, ≈ 70 %).
    pub train: Vec<usize>,
    /// Validation samples, round(0.15 n).
    pub validation: Vec<usize>,
    /// Test samples, round(0.15 n).
    pub test: Vec<usize>,
}

impl Split {
    /// `dividerand` 70/15/15 over single samples: a ChaCha8 permutation of 0..n seeded with `seed`; its first
    /// n − 2·round(0.15 n) entries train, the next round(0.15 n) validate, the last round(0.15 n) test.
    pub fn random(n: usize, seed: u64) -> Self {
        let n_val = (0.15 * n as f64).round() as usize; // SPEC §6.4
        let n_test = n_val;
        let n_train = n.saturating_sub(n_val + n_test);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut perm: Vec<usize> = (0..n).collect();
        // Fisher–Yates with u64 draws, so the permutation is the same on every platform.
        for i in (1..n).rev() {
            let j = rng.random_range(0..=i as u64) as usize;
            perm.swap(i, j);
        }
        let mut train = perm[..n_train].to_vec();
        let mut validation = perm[n_train..n_train + n_val].to_vec();
        let mut test = perm[n_train + n_val..].to_vec();
        train.sort_unstable();
        validation.sort_unstable();
        test.sort_unstable();
        Split {
            train,
            validation,
            test,
        }
    }
}

/// Normalised babbling data, ready for Levenberg–Marquardt.
#[derive(Debug, Clone)]
pub struct TrainingData {
    inputs: usize,
    samples: usize,
    x: Vec<f64>,
    t: Vec<f64>,
    input_maps: Vec<MapMinMax>,
    target_map: MapMinMax,
    split: Split,
}

impl TrainingData {
    /// The least number of samples: round(0.15 n) ≥ 1 so that validation and test are not empty.
    pub const MIN_SAMPLES: usize = 4;

    /// Validates the data, fits mapminmax on all samples (SPEC §6.3), normalises and splits it with
    /// [`Split::random`]`(n, seed)`.
    ///
    /// `inputs` holds one vector per input signal (in the order of the network's inputs), each of length n;
    /// `target_rad` the joint angle of each sample in rad.
    pub fn new(inputs: &[Vec<f64>], target_rad: &[f64], seed: u64) -> Result<TrainingData, DataError> {
        Self::validate(inputs, target_rad)?;
        let split = Split::random(target_rad.len(), seed);
        Ok(Self::build(inputs, target_rad, split))
    }

    /// As [`new`](Self::new), with a given split (every index < n; the sets should be disjoint).
    ///
    /// # Panics
    /// If an index of `split` is out of range.
    pub fn with_split(
        inputs: &[Vec<f64>],
        target_rad: &[f64],
        split: Split,
    ) -> Result<TrainingData, DataError> {
        Self::validate(inputs, target_rad)?;
        let n = target_rad.len();
        assert!(
            split
                .train
                .iter()
                .chain(&split.validation)
                .chain(&split.test)
                .all(|&k| k < n),
            "split index out of range"
        );
        if split.train.is_empty() || split.validation.is_empty() {
            return Err(DataError::TooFewSamples {
                samples: n,
                minimum: Self::MIN_SAMPLES,
            });
        }
        Ok(Self::build(inputs, target_rad, split))
    }

    fn validate(inputs: &[Vec<f64>], target_rad: &[f64]) -> Result<(), DataError> {
        if inputs.is_empty() {
            return Err(DataError::NoInputs);
        }
        let n = target_rad.len();
        if n == 0 {
            return Err(DataError::Empty);
        }
        for (input, signal) in inputs.iter().enumerate() {
            if signal.len() != n {
                return Err(DataError::LengthMismatch {
                    input,
                    len: signal.len(),
                    expected: n,
                });
            }
        }
        if n < Self::MIN_SAMPLES {
            return Err(DataError::TooFewSamples {
                samples: n,
                minimum: Self::MIN_SAMPLES,
            });
        }
        for (input, signal) in inputs.iter().enumerate() {
            if let Some(sample) = signal.iter().position(|v| !v.is_finite()) {
                return Err(DataError::NonFiniteInput {
                    input,
                    sample,
                    value: signal[sample],
                });
            }
        }
        if let Some(sample) = target_rad.iter().position(|v| !v.is_finite()) {
            return Err(DataError::NonFiniteTarget {
                sample,
                value: target_rad[sample],
            });
        }
        Ok(())
    }

    fn build(inputs: &[Vec<f64>], target_rad: &[f64], split: Split) -> TrainingData {
        let r = inputs.len();
        let n = target_rad.len();
        let input_maps: Vec<MapMinMax> = inputs.iter().map(|s| MapMinMax::fit(s)).collect();
        let target_map = MapMinMax::fit(target_rad);
        let mut x = vec![0.0; n * r];
        for (i, (signal, map)) in inputs.iter().zip(&input_maps).enumerate() {
            for (k, &v) in signal.iter().enumerate() {
                x[k * r + i] = map.apply(v);
            }
        }
        let t = target_rad.iter().map(|&v| target_map.apply(v)).collect();
        TrainingData {
            inputs: r,
            samples: n,
            x,
            t,
            input_maps,
            target_map,
            split,
        }
    }

    /// Number of inputs R.
    pub fn input_count(&self) -> usize {
        self.inputs
    }

    /// Number of samples n (all three sets).
    pub fn sample_count(&self) -> usize {
        self.samples
    }

    /// Normalised inputs, row-major n × R: sample k is `inputs_normalised()[k*R..(k+1)*R]`.
    pub fn inputs_normalised(&self) -> &[f64] {
        &self.x
    }

    /// Normalised inputs of sample `k` (length R).
    pub fn sample(&self, k: usize) -> &[f64] {
        &self.x[k * self.inputs..(k + 1) * self.inputs]
    }

    /// Normalised targets (n).
    pub fn targets_normalised(&self) -> &[f64] {
        &self.t
    }

    /// The split into training, validation and test samples.
    pub fn split(&self) -> &Split {
        &self.split
    }

    /// The mapminmax of each input signal.
    pub fn input_maps(&self) -> &[MapMinMax] {
        &self.input_maps
    }

    /// The mapminmax of the target angle (rad).
    pub fn target_map(&self) -> MapMinMax {
        self.target_map
    }

    /// Per-input minima over all samples (physical units).
    pub fn input_min(&self) -> Vec<f64> {
        self.input_maps.iter().map(|m| m.min).collect()
    }

    /// Per-input maxima over all samples (physical units).
    pub fn input_max(&self) -> Vec<f64> {
        self.input_maps.iter().map(|m| m.max).collect()
    }

    /// Smallest target angle (rad).
    pub fn target_min_rad(&self) -> f64 {
        self.target_map.min
    }

    /// Largest target angle (rad).
    pub fn target_max_rad(&self) -> f64 {
        self.target_map.max
    }

    /// rad per normalised output unit, (t_max − t_min)/2: the factor of the Jacobian rows (SPEC §6.8).
    pub fn target_half_range_rad(&self) -> f64 {
        self.target_map.half_range()
    }

    /// Normalises one physical input vector (length R) with the babbling maps into `out`.
    pub fn normalise_inputs_into(&self, physical: &[f64], out: &mut [f64]) {
        for ((o, &v), map) in out.iter_mut().zip(physical).zip(&self.input_maps) {
            *o = map.apply(v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_sizes_for_15001_samples() {
        let s = Split::random(15001, 7);
        assert_eq!(
            (s.train.len(), s.validation.len(), s.test.len()),
            (10501, 2250, 2250)
        );
    }

    #[test]
    fn split_is_disjoint_and_covering() {
        let n = 15001;
        let s = Split::random(n, 42);
        let mut seen = vec![0u8; n];
        for &k in s.train.iter().chain(&s.validation).chain(&s.test) {
            seen[k] += 1;
        }
        assert!(seen.iter().all(|&c| c == 1));
    }

    #[test]
    fn split_is_seeded() {
        assert_eq!(Split::random(1000, 3), Split::random(1000, 3));
        assert_ne!(Split::random(1000, 3), Split::random(1000, 4));
    }

    #[test]
    fn split_interleaves_sets_in_time() {
        // Per-sample division (SPEC §6.4): validation samples are spread over the whole record.
        let s = Split::random(10000, 1);
        assert!(s.validation[0] < 100 && *s.validation.last().unwrap() > 9900);
    }

    #[test]
    fn mapminmax_maps_range_to_unit_interval_and_back() {
        let m = MapMinMax::fit(&[2.0, 5.0, 3.0, 10.0]);
        assert_eq!(m.apply(2.0), -1.0);
        assert_eq!(m.apply(10.0), 1.0);
        assert_eq!(m.apply(6.0), 0.0);
        assert!((m.reverse(m.apply(3.7)) - 3.7).abs() < 1e-15);
        assert_eq!(m.half_range(), 4.0);
    }

    #[test]
    fn mapminmax_constant_row_uses_gain_one() {
        let m = MapMinMax::fit(&[1.5, 1.5, 1.5]);
        assert_eq!(m.apply(1.5), -1.0);
        assert_eq!(m.apply(2.0), -0.5);
        assert_eq!(m.reverse(-1.0), 1.5);
        assert!(m.apply(1.5).is_finite());
    }

    #[test]
    fn training_data_normalises_row_major() {
        let a = vec![0.0, 1.0, 2.0, 3.0, 4.0];
        let b = vec![10.0, 10.0, 30.0, 20.0, 20.0];
        let t = vec![1.0, 2.0, 3.0, 4.0, 5.0];
        let d = TrainingData::new(&[a, b], &t, 0).unwrap();
        assert_eq!(d.input_count(), 2);
        assert_eq!(d.sample(2), &[0.0, 1.0]);
        assert_eq!(d.sample(0), &[-1.0, -1.0]);
        assert_eq!(d.targets_normalised()[4], 1.0);
        assert_eq!(d.input_min(), vec![0.0, 10.0]);
        assert_eq!(d.input_max(), vec![4.0, 30.0]);
        assert_eq!((d.target_min_rad(), d.target_max_rad()), (1.0, 5.0));
        assert_eq!(d.target_half_range_rad(), 2.0);
    }

    #[test]
    fn bad_data_is_rejected_with_location() {
        let ok = vec![0.0; 10];
        assert_eq!(TrainingData::new(&[], &ok, 0).unwrap_err(), DataError::NoInputs);
        assert_eq!(
            TrainingData::new(&[vec![]], &[], 0).unwrap_err(),
            DataError::Empty
        );
        assert_eq!(
            TrainingData::new(&[ok.clone(), vec![0.0; 9]], &ok, 0).unwrap_err(),
            DataError::LengthMismatch {
                input: 1,
                len: 9,
                expected: 10
            }
        );
        let mut bad = ok.clone();
        bad[7] = f64::NAN;
        let err = TrainingData::new(&[ok.clone(), bad.clone()], &ok, 0).unwrap_err();
        assert!(
            matches!(
                err,
                DataError::NonFiniteInput {
                    input: 1,
                    sample: 7,
                    ..
                }
            ),
            "{err}"
        );
        bad[7] = f64::INFINITY;
        let err = TrainingData::new(std::slice::from_ref(&ok), &bad, 0).unwrap_err();
        assert!(
            matches!(err, DataError::NonFiniteTarget { sample: 7, .. }),
            "{err}"
        );
        assert_eq!(
            TrainingData::new(&[vec![0.0; 3]], &[0.0; 3], 0).unwrap_err(),
            DataError::TooFewSamples {
                samples: 3,
                minimum: 4
            }
        );
    }
}
