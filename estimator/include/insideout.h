/* insideout estimator: C surface of the Rust `estimator` crate (feature `ffi`; build the static library with
 * `cargo build --release --manifest-path estimator/ffi-staticlib/Cargo.toml --target thumbv7em-none-eabihf`).
 *
 * Usage:
 *     static _Alignas(8) uint8_t model[INSIDEOUT_MODEL_STORAGE];   // >= insideout_model_size()
 *     if (insideout_decode(blob, blob_len, model, sizeof model) == INSIDEOUT_OK) {
 *         float x[6] = { x3, dx3, x5, dx5, fT1, fT2 };              // bio-inspired order (rad, rad/s, N)
 *         insideout_estimate_t e;
 *         if (insideout_estimate(model, x, 6, &e) == INSIDEOUT_OK) use(e.joint_angle_rad, e.extrapolating);
 *     }
 *
 * The model holds any network of up to 6 inputs and 32 hidden units. No function allocates or aborts. */
#ifndef INSIDEOUT_H
#define INSIDEOUT_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Storage large enough for a decoded model on 32- and 64-bit targets (insideout_model_size() tells exactly). */
#define INSIDEOUT_MODEL_STORAGE 1280

#define INSIDEOUT_OK 0
#define INSIDEOUT_E_ARGUMENT (-1)            /* null pointer, storage too small or misaligned */
#define INSIDEOUT_E_BAD_MAGIC (-2)
#define INSIDEOUT_E_UNSUPPORTED_VERSION (-3)
#define INSIDEOUT_E_TRUNCATED (-4)
#define INSIDEOUT_E_BAD_CRC (-5)
#define INSIDEOUT_E_TOO_LARGE (-6)           /* more than 6 inputs or 32 hidden units */
#define INSIDEOUT_E_INVALID_BLOB (-7)        /* malformed, wrong dimensions, non-finite weights, empty ranges */
#define INSIDEOUT_E_INPUT_COUNT (-8)
#define INSIDEOUT_E_NON_FINITE_INPUT (-9)
#define INSIDEOUT_E_NON_FINITE_OUTPUT (-10)

typedef struct {
    float joint_angle_rad; /* estimated joint angle, rad, pi = upright */
    uint8_t extrapolating; /* 1 if an input lies beyond the babbled range by more than 5 % of it */
} insideout_estimate_t;

/* Bytes and alignment the model storage needs. */
size_t insideout_model_size(void);
size_t insideout_model_align(void);

/* Decodes a weight blob (format: estimator/BLOB.md) into `storage`. Returns INSIDEOUT_OK or a negative code. */
int32_t insideout_decode(const uint8_t *blob, size_t len, void *storage, size_t storage_len);

/* Estimates from `count` inputs with a model decoded into `storage`. Returns INSIDEOUT_OK or a negative code. */
int32_t insideout_estimate(const void *storage, const float *inputs, size_t count, insideout_estimate_t *out);

/* A network trained behind an input low-pass (a version-2 blob) must read its inputs through the same filter:
 * insideout_input_lowpass_alpha returns 1 and writes alpha if it has one, 0 if it reads them as measured.
 * insideout_filter_inputs filters one frame of `count` inputs in place (a model without a filter leaves them
 * alone); keep `count` floats of `state` and the byte `started` (0 before a stream's first frame) between frames:
 *     static float state[6]; static uint8_t started = 0;
 *     insideout_filter_inputs(model, state, &started, x, 6);   // then insideout_estimate(model, x, 6, &e)
 * Returns INSIDEOUT_OK or a negative code. A frame holding a NaN or an infinity is refused with
 * INSIDEOUT_E_NON_FINITE_INPUT before it is filtered (the frame, `state` and `started` left as they were), so the
 * stream goes on with the next finite frame, as in the firmware and the exported C. */
int32_t insideout_input_lowpass_alpha(const void *storage, float *alpha);
int32_t insideout_filter_inputs(const void *storage, float *state, uint8_t *started, float *inputs, size_t count);

#ifdef __cplusplus
}
#endif

#endif /* INSIDEOUT_H */
