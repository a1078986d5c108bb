//! A C surface (feature `ffi`): decode a blob into caller-provided storage and estimate from it. The header is
//! `include/insideout.h`; `ffi-staticlib/` builds these functions into a static library for C firmware.
//!
//! The model type is the default [`Model`] (`Model<6, 32>`: any network of up to 6 inputs and 32 hidden units).
//! Every function returns 0 on success and a negative `INSIDEOUT_E_*` code otherwise; no function panics.
#![allow(unsafe_code)]

use core::ffi::c_void;
use core::mem::{align_of, size_of};

use crate::error::{BlobError, EstimateError};
use crate::model::Model;

/// The model type behind the C surface.
pub type FfiModel = Model<6, 32>;

/// Success.
pub const INSIDEOUT_OK: i32 = 0;
/// A null pointer, storage too small or misaligned.
pub const INSIDEOUT_E_ARGUMENT: i32 = -1;
/// [`BlobError::BadMagic`].
pub const INSIDEOUT_E_BAD_MAGIC: i32 = -2;
/// [`BlobError::UnsupportedVersion`].
pub const INSIDEOUT_E_UNSUPPORTED_VERSION: i32 = -3;
/// [`BlobError::Truncated`].
pub const INSIDEOUT_E_TRUNCATED: i32 = -4;
/// [`BlobError::BadCrc`].
pub const INSIDEOUT_E_BAD_CRC: i32 = -5;
/// [`BlobError::TooLarge`]: the network does not fit `Model<6, 32>`.
pub const INSIDEOUT_E_TOO_LARGE: i32 = -6;
/// Any other [`BlobError`] (malformed, wrong dimensions, non-finite weights, empty ranges, …).
pub const INSIDEOUT_E_INVALID_BLOB: i32 = -7;
/// [`EstimateError::WrongInputCount`].
pub const INSIDEOUT_E_INPUT_COUNT: i32 = -8;
/// [`EstimateError::NonFiniteInput`].
pub const INSIDEOUT_E_NON_FINITE_INPUT: i32 = -9;
/// [`EstimateError::NonFiniteOutput`] (or any other estimate error).
pub const INSIDEOUT_E_NON_FINITE_OUTPUT: i32 = -10;

/// One estimate, as C sees it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InsideoutEstimate {
    /// The estimated joint angle (rad, π = upright).
    pub joint_angle_rad: f32,
    /// 1 if some input lies beyond the babbled range by more than the margin, else 0.
    pub extrapolating: u8,
}

fn blob_code(e: BlobError) -> i32 {
    match e {
        BlobError::BadMagic => INSIDEOUT_E_BAD_MAGIC,
        BlobError::UnsupportedVersion { .. } => INSIDEOUT_E_UNSUPPORTED_VERSION,
        BlobError::Truncated => INSIDEOUT_E_TRUNCATED,
        BlobError::BadCrc { .. } => INSIDEOUT_E_BAD_CRC,
        BlobError::TooLarge { .. } => INSIDEOUT_E_TOO_LARGE,
        _ => INSIDEOUT_E_INVALID_BLOB,
    }
}

fn estimate_code(e: EstimateError) -> i32 {
    match e {
        EstimateError::WrongInputCount { .. } => INSIDEOUT_E_INPUT_COUNT,
        EstimateError::NonFiniteInput { .. } => INSIDEOUT_E_NON_FINITE_INPUT,
        _ => INSIDEOUT_E_NON_FINITE_OUTPUT,
    }
}

/// Bytes of storage a decoded model needs (`sizeof` of the Rust `Model<6, 32>` on this target).
#[no_mangle]
pub extern "C" fn insideout_model_size() -> usize {
    size_of::<FfiModel>()
}

/// Alignment the storage must have.
#[no_mangle]
pub extern "C" fn insideout_model_align() -> usize {
    align_of::<FfiModel>()
}

/// Decodes the `len`-byte blob at `blob` into `storage` (`storage_len` bytes, aligned to
/// [`insideout_model_align`]), in place. On failure (other than `INSIDEOUT_E_ARGUMENT`) `storage` holds an empty
/// model that refuses every estimate with `INSIDEOUT_E_INPUT_COUNT`.
///
/// # Safety
/// `blob` must point to `len` readable bytes and `storage` to `storage_len` writable bytes (or be null, which is
/// reported as `INSIDEOUT_E_ARGUMENT`).
#[no_mangle]
pub unsafe extern "C" fn insideout_decode(
    blob: *const u8,
    len: usize,
    storage: *mut c_void,
    storage_len: usize,
) -> i32 {
    if blob.is_null() || storage.is_null() || storage_len < size_of::<FfiModel>() {
        return INSIDEOUT_E_ARGUMENT;
    }
    if (storage as usize) % align_of::<FfiModel>() != 0 {
        return INSIDEOUT_E_ARGUMENT;
    }
    // SAFETY: the caller guarantees `len` readable bytes at `blob`.
    let bytes = unsafe { core::slice::from_raw_parts(blob, len) };
    let model = storage.cast::<FfiModel>();
    // SAFETY: non-null, aligned and large enough (checked above); writable per the caller's contract. Writing an
    // empty model first makes the storage a valid `Model`, which `decode_into` then fills in place.
    let model = unsafe {
        model.write(FfiModel::empty());
        &mut *model
    };
    match crate::blob::decode_into(bytes, None, model) {
        Ok(()) => INSIDEOUT_OK,
        Err(e) => blob_code(e),
    }
}

/// Estimates the joint angle from `count` inputs (the sensory set's order) with the model in `storage`.
///
/// # Safety
/// `storage` must hold a model written by a successful [`insideout_decode`]; `inputs` must point to `count`
/// readable floats; `out` must be writable. Null pointers are reported as `INSIDEOUT_E_ARGUMENT`.
#[no_mangle]
pub unsafe extern "C" fn insideout_estimate(
    storage: *const c_void,
    inputs: *const f32,
    count: usize,
    out: *mut InsideoutEstimate,
) -> i32 {
    if storage.is_null() || inputs.is_null() || out.is_null() {
        return INSIDEOUT_E_ARGUMENT;
    }
    if (storage as usize) % align_of::<FfiModel>() != 0 || (inputs as usize) % align_of::<f32>() != 0 {
        return INSIDEOUT_E_ARGUMENT;
    }
    // SAFETY: per the caller's contract, `storage` holds a decoded model and `inputs` `count` floats.
    let (model, x) = unsafe {
        (
            &*storage.cast::<FfiModel>(),
            core::slice::from_raw_parts(inputs, count),
        )
    };
    match model.estimate(x) {
        Ok(e) => {
            let value = InsideoutEstimate {
                joint_angle_rad: e.joint_angle_rad,
                extrapolating: u8::from(e.extrapolating),
            };
            // SAFETY: non-null; writable per the caller's contract.
            unsafe { out.write_unaligned(value) };
            INSIDEOUT_OK
        }
        Err(e) => estimate_code(e),
    }
}

/// The input low-pass of the model in `storage`: writes its α to `alpha` and returns 1 when the network reads its
/// inputs through a low-pass (a version-2 blob, `BLOB.md`), returns 0 (leaving `alpha` alone) when it reads them as
/// measured, or `INSIDEOUT_E_ARGUMENT`.
///
/// # Safety
/// `storage` must hold a model written by a successful [`insideout_decode`]; `alpha` must be writable.
#[no_mangle]
pub unsafe extern "C" fn insideout_input_lowpass_alpha(storage: *const c_void, alpha: *mut f32) -> i32 {
    if storage.is_null() || alpha.is_null() || (storage as usize) % align_of::<FfiModel>() != 0 {
        return INSIDEOUT_E_ARGUMENT;
    }
    // SAFETY: per the caller's contract, `storage` holds a decoded model.
    let model = unsafe { &*storage.cast::<FfiModel>() };
    match model.input_filter {
        Some(filter) => {
            // SAFETY: non-null; writable per the caller's contract.
            unsafe { alpha.write_unaligned(filter.alpha) };
            1
        }
        None => 0,
    }
}

/// Passes one frame of `count` inputs, in place, through the input low-pass of the model in `storage` (a model
/// without one leaves them alone): the caller keeps `count` floats of `state` and the flag `started` (0 before a
/// stream's first frame; the call sets it to 1) between frames, and calls this on every frame in order before
/// [`insideout_estimate`]. The arithmetic is the Rust `InputFilterState`'s, so the estimates are the trainer's.
/// A frame holding a NaN or an infinity is refused with `INSIDEOUT_E_NON_FINITE_INPUT` before it is filtered: the
/// frame, `state` and `started` are left as they were, so the stream goes on with the next finite frame.
///
/// # Safety
/// `storage` must hold a decoded model; `state` and `inputs` must point to `count` readable and writable floats
/// and `started` to a writable byte. Null pointers are reported as `INSIDEOUT_E_ARGUMENT`.
#[no_mangle]
pub unsafe extern "C" fn insideout_filter_inputs(
    storage: *const c_void,
    state: *mut f32,
    started: *mut u8,
    inputs: *mut f32,
    count: usize,
) -> i32 {
    if storage.is_null() || state.is_null() || started.is_null() || inputs.is_null() {
        return INSIDEOUT_E_ARGUMENT;
    }
    let aligned = (storage as usize) % align_of::<FfiModel>() == 0
        && (state as usize) % align_of::<f32>() == 0
        && (inputs as usize) % align_of::<f32>() == 0;
    if !aligned {
        return INSIDEOUT_E_ARGUMENT;
    }
    // SAFETY: per the caller's contract, `storage` holds a decoded model, `state` and `inputs` `count` floats each
    // (distinct buffers) and `started` one byte.
    let (model, state, started, inputs) = unsafe {
        (
            &*storage.cast::<FfiModel>(),
            core::slice::from_raw_parts_mut(state, count),
            &mut *started,
            core::slice::from_raw_parts_mut(inputs, count),
        )
    };
    // Checked before filtering, as the firmware checks a frame: a non-finite sample would stay in the state.
    if inputs.iter().any(|x| !x.is_finite()) {
        return INSIDEOUT_E_NON_FINITE_INPUT;
    }
    let Some(filter) = model.input_filter else {
        return INSIDEOUT_OK;
    };
    crate::filter::filter_frame(filter.alpha, *started != 0, state, inputs);
    *started = 1;
    INSIDEOUT_OK
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOLDEN_V2: &[u8] = include_bytes!("../tests/fixtures/golden-v2.blob");

    /// The golden version-2 blob (with an input low-pass) decoded through the C surface into `storage`, and the
    /// same model decoded in Rust.
    fn golden_v2_in(storage: &mut Storage) -> (*mut c_void, FfiModel) {
        let p = storage.0.as_mut_ptr().cast::<c_void>();
        assert_eq!(
            unsafe { insideout_decode(GOLDEN_V2.as_ptr(), GOLDEN_V2.len(), p, 2048) },
            INSIDEOUT_OK
        );
        (p, crate::blob::decode(GOLDEN_V2).unwrap())
    }

    #[test]
    fn a_non_finite_frame_is_refused_before_the_filter_and_the_stream_goes_on() {
        let mut storage = Storage([0; 2048]);
        let (p, model) = golden_v2_in(&mut storage);
        let mut rust_state = model.input_filter_state();
        let (mut c_state, mut started) = ([0.0_f32; 6], 0_u8);
        for k in 0..12 {
            if k % 4 == 0 {
                // A bad frame between the good ones, the first frame of the stream among them.
                for bad_value in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
                    let mut bad: [f32; 6] = core::array::from_fn(|i| i as f32);
                    bad[k % 6] = bad_value;
                    let before = (c_state, started);
                    let rc = unsafe {
                        insideout_filter_inputs(p, c_state.as_mut_ptr(), &mut started, bad.as_mut_ptr(), 6)
                    };
                    assert_eq!(rc, INSIDEOUT_E_NON_FINITE_INPUT, "frame {k}");
                    assert_eq!(
                        (c_state.map(f32::to_bits), started),
                        (before.0.map(f32::to_bits), before.1)
                    );
                    assert_eq!(
                        bad[k % 6].to_bits(),
                        bad_value.to_bits(),
                        "the frame is left alone"
                    );
                }
            }
            let frame: [f32; 6] = core::array::from_fn(|i| ((k * 5 + i * 3) % 7) as f32 - 3.0);
            let (mut via_c, mut via_rust) = (frame, frame);
            let rc = unsafe {
                insideout_filter_inputs(p, c_state.as_mut_ptr(), &mut started, via_c.as_mut_ptr(), 6)
            };
            assert_eq!(rc, INSIDEOUT_OK);
            rust_state.apply(&mut via_rust);
            assert_eq!(via_c.map(f32::to_bits), via_rust.map(f32::to_bits), "frame {k}");
        }
    }

    #[test]
    fn c_surface_filters_like_the_rust_state_and_passes_unfiltered_models() {
        assert!(
            insideout_model_size() <= 1280,
            "INSIDEOUT_MODEL_STORAGE in insideout.h is too small"
        );
        let mut storage = Storage([0; 2048]);
        let (p, model) = golden_v2_in(&mut storage);
        let mut alpha = 0.0_f32;
        assert_eq!(unsafe { insideout_input_lowpass_alpha(p, &mut alpha) }, 1);
        assert_eq!(Some(alpha), model.input_filter.map(|f| f.alpha));
        let mut rust_state = model.input_filter_state();
        let (mut c_state, mut started) = ([0.0_f32; 6], 0_u8);
        for k in 0..20 {
            let frame: [f32; 6] = core::array::from_fn(|i| ((k * 7 + i * 3) % 11) as f32 - 5.0);
            let (mut via_c, mut via_rust) = (frame, frame);
            let rc = unsafe {
                insideout_filter_inputs(p, c_state.as_mut_ptr(), &mut started, via_c.as_mut_ptr(), 6)
            };
            assert_eq!(rc, INSIDEOUT_OK);
            rust_state.apply(&mut via_rust);
            assert_eq!(via_c.map(f32::to_bits), via_rust.map(f32::to_bits), "frame {k}");
            assert_eq!(started, 1);
        }
        // The version-1 golden network has no filter: the frame passes and α is not written.
        assert_eq!(
            unsafe { insideout_decode(GOLDEN.as_ptr(), GOLDEN.len(), p, 2048) },
            INSIDEOUT_OK
        );
        let mut alpha = -1.0_f32;
        assert_eq!(unsafe { insideout_input_lowpass_alpha(p, &mut alpha) }, 0);
        assert_eq!(alpha, -1.0);
        let mut frame = [1.0_f32, 2.0, 3.0, 4.0, 5.0, 6.0];
        let rc =
            unsafe { insideout_filter_inputs(p, c_state.as_mut_ptr(), &mut started, frame.as_mut_ptr(), 6) };
        assert_eq!((rc, frame), (INSIDEOUT_OK, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]));
        let null = core::ptr::null_mut();
        assert_eq!(
            unsafe { insideout_filter_inputs(p, null, &mut started, frame.as_mut_ptr(), 6) },
            INSIDEOUT_E_ARGUMENT
        );
        let mut bad = [1.0_f32, f32::NAN, 3.0, 4.0, 5.0, 6.0];
        assert_eq!(
            unsafe { insideout_filter_inputs(p, c_state.as_mut_ptr(), &mut started, bad.as_mut_ptr(), 6) },
            INSIDEOUT_E_NON_FINITE_INPUT
        );
        assert_eq!(
            unsafe { insideout_input_lowpass_alpha(p, null) },
            INSIDEOUT_E_ARGUMENT
        );
    }

    const GOLDEN: &[u8] = include_bytes!("../tests/fixtures/golden-v1.blob");

    /// Storage as a C caller would declare it: an aligned byte buffer.
    #[repr(C, align(8))]
    struct Storage([u8; 2048]);

    #[test]
    fn c_surface_decodes_and_estimates_like_the_rust_api() {
        assert!(insideout_model_size() <= 2048 && insideout_model_align() <= 8);
        let mut storage = Storage([0; 2048]);
        let p = storage.0.as_mut_ptr().cast::<c_void>();
        let rc = unsafe { insideout_decode(GOLDEN.as_ptr(), GOLDEN.len(), p, 2048) };
        assert_eq!(rc, INSIDEOUT_OK);
        let x = [-0.5_f32, -0.5, 0.6, 2.6, 5.0, 8.3];
        let mut out = InsideoutEstimate {
            joint_angle_rad: 0.0,
            extrapolating: 9,
        };
        let rc = unsafe { insideout_estimate(p, x.as_ptr(), x.len(), &mut out) };
        assert_eq!(rc, INSIDEOUT_OK);
        let model: FfiModel = crate::blob::decode(GOLDEN).unwrap();
        let e = model.estimate(&x).unwrap();
        assert_eq!(
            out,
            InsideoutEstimate {
                joint_angle_rad: e.joint_angle_rad,
                extrapolating: 0
            }
        );
        // Errors come back as codes.
        let rc = unsafe { insideout_estimate(p, x.as_ptr(), 5, &mut out) };
        assert_eq!(rc, INSIDEOUT_E_INPUT_COUNT);
        let nan = [f32::NAN; 6];
        assert_eq!(
            unsafe { insideout_estimate(p, nan.as_ptr(), 6, &mut out) },
            INSIDEOUT_E_NON_FINITE_INPUT
        );
    }

    #[test]
    fn c_surface_reports_bad_arguments_and_bad_blobs() {
        let mut storage = Storage([0; 2048]);
        let p = storage.0.as_mut_ptr().cast::<c_void>();
        let null = core::ptr::null();
        assert_eq!(
            unsafe { insideout_decode(null, 0, p, 2048) },
            INSIDEOUT_E_ARGUMENT
        );
        assert_eq!(
            unsafe { insideout_decode(GOLDEN.as_ptr(), GOLDEN.len(), p, 16) },
            INSIDEOUT_E_ARGUMENT
        );
        let misaligned = unsafe { storage.0.as_mut_ptr().add(1) }.cast::<c_void>();
        assert_eq!(
            unsafe { insideout_decode(GOLDEN.as_ptr(), GOLDEN.len(), misaligned, 2000) },
            INSIDEOUT_E_ARGUMENT
        );
        let mut bad = GOLDEN.to_vec();
        bad[100] ^= 1;
        assert_eq!(
            unsafe { insideout_decode(bad.as_ptr(), bad.len(), p, 2048) },
            INSIDEOUT_E_BAD_CRC
        );
        assert_eq!(
            unsafe { insideout_decode(GOLDEN.as_ptr(), 3, p, 2048) },
            INSIDEOUT_E_TRUNCATED
        );
        bad[0] = 0;
        assert_eq!(
            unsafe { insideout_decode(bad.as_ptr(), bad.len(), p, 2048) },
            INSIDEOUT_E_BAD_MAGIC
        );
        let mut out = InsideoutEstimate {
            joint_angle_rad: 0.0,
            extrapolating: 0,
        };
        assert_eq!(
            unsafe { insideout_estimate(null.cast(), null.cast(), 0, &mut out) },
            INSIDEOUT_E_ARGUMENT
        );
    }
}
