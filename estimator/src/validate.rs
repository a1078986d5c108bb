//! The value checks shared by building a network (`network`, `model`) and decoding or encoding a blob (`blob`).
//! Each returns the [`BlobError`] that names the field at fault. This module depends on `error` and `sensory`
//! only, so every module above it can use it.

use crate::error::BlobError;
use crate::sensory::SensorySet;

/// 2 / (max − min) for a mapminmax range, or [`BlobError::InvalidRange`].
pub(crate) fn range_gain(field: &'static str, index: usize, min: f32, max: f32) -> Result<f32, BlobError> {
    let width = max - min;
    let gain = 2.0 / width;
    // Written so that NaN fails every test.
    let valid = width > 0.0 && width.is_finite() && gain.is_finite() && gain > 0.0;
    if !valid {
        return Err(BlobError::InvalidRange { field, index });
    }
    Ok(gain)
}

/// `Ok(v)` if `v` is finite, else [`BlobError::NonFiniteWeight`].
pub(crate) fn finite(field: &'static str, index: usize, v: f32) -> Result<f32, BlobError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(BlobError::NonFiniteWeight { field, index })
    }
}

/// [`BlobError::DimensionMismatch`] unless `inputs` is the set's input count.
pub(crate) fn check_input_count(set: SensorySet, inputs: usize) -> Result<(), BlobError> {
    if inputs == set.input_count() {
        Ok(())
    } else {
        Err(BlobError::DimensionMismatch {
            field: "inputs",
            expected: set.input_count(),
            found: inputs,
        })
    }
}
