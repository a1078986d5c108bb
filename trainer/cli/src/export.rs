//! `insideout export`: a decoded weight blob as JSON (every weight, the normalisation and the provenance), as a C
//! header (`static const float` arrays, `#define`s for the dimensions, and the blob bytes as a `uint8_t` array), or
//! as a self-contained C99 estimator (`--format c`: the weights, the scaling, the forward pass with the rational
//! tanh and the extrapolation flag, header-only, no Rust and no libm) that gives the f32 bits of the Rust estimator
//! (see `docs/c-export.md`).
//!
//! Floats are written in Rust's shortest round-trip form, so the JSON and the C literals give back the exact f32
//! values of the blob.

use std::fmt::Write as _;

use estimator::math::{RATIONAL_CLAMP as TANH_CLAMP, RATIONAL_P as TANH_P, RATIONAL_Q as TANH_Q};
use serde::Serialize;
use trainer::HostModel;

/// Version of the JSON export layout (bumped when a key changes meaning).
pub const EXPORT_FORMAT_VERSION: u32 = 1;

/// The input low-pass of an export.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ExportedLowPass {
    /// τ (s).
    pub time_constant_s: f32,
    /// T (s), the sample period of the training data.
    pub sample_period_s: f32,
    /// α = 1 − exp(−T/τ), as stored.
    pub alpha: f32,
}

/// Everything the exporters write: the network in plain vectors (f32, as stored in the blob), plus the blob bytes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExportedModel {
    /// [`EXPORT_FORMAT_VERSION`].
    pub export_format_version: u32,
    /// Sensory set, CLI name (`bio`, …).
    pub sensory_set: String,
    /// The set's one-byte blob code.
    pub sensory_set_code: u8,
    /// The input signals, in network-input order, as CSV column names (unit included).
    pub input_columns: Vec<String>,
    /// Number of inputs R.
    pub inputs: usize,
    /// Number of hidden units H.
    pub hidden: usize,
    /// mapminmax minimum per input (SPEC §6.3).
    pub input_min: Vec<f32>,
    /// mapminmax maximum per input.
    pub input_max: Vec<f32>,
    /// mapminmax minimum of the target (rad).
    pub target_min_rad: f32,
    /// mapminmax maximum of the target (rad).
    pub target_max_rad: f32,
    /// Input weights, hidden × inputs, row-major.
    pub w1: Vec<f32>,
    /// Hidden biases.
    pub b1: Vec<f32>,
    /// Output weights (one per hidden unit).
    pub w2: Vec<f32>,
    /// Output bias.
    pub b2: f32,
    /// The blob's provenance, as the estimator serialises it.
    pub provenance: serde_json::Value,
    /// The input low-pass the network reads its inputs through (a version-2 blob), or null: `time_constant_s`,
    /// `sample_period_s` and the `alpha` of y ← y + α·(x − y) (`estimator/BLOB.md`).
    pub input_lowpass: Option<ExportedLowPass>,
    /// The blob bytes.
    #[serde(skip)]
    pub blob: Vec<u8>,
    /// Length of the blob in bytes.
    pub blob_len: usize,
    /// CRC-32 of the blob as stored in it (hex), for cross-checks.
    pub blob_crc32: Option<String>,
    /// The decoded network's extrapolation margin (a fraction of each input's range; the C estimator's flag).
    #[serde(skip)]
    pub extrapolation_margin: f32,
}

impl ExportedModel {
    /// The export of a decoded `model` and the blob `bytes` it came from.
    pub fn new(bytes: Vec<u8>, model: &HostModel) -> ExportedModel {
        let net = &model.network;
        let (t_min, t_max) = net.target_range_rad();
        let w1 = (0..net.hidden())
            .filter_map(|j| net.w1_row(j))
            .flat_map(|row| row.into_iter())
            .collect();
        let crc = estimator::inspect(&bytes)
            .ok()
            .map(|h| format!("{:08x}", h.crc_stored));
        ExportedModel {
            export_format_version: EXPORT_FORMAT_VERSION,
            sensory_set: model.sensory_set.cli_name().to_string(),
            sensory_set_code: model.sensory_set.code(),
            input_columns: model
                .sensory_set
                .signals()
                .iter()
                .map(|s| s.column_name().to_string())
                .collect(),
            inputs: net.inputs(),
            hidden: net.hidden(),
            input_min: net.input_min().to_vec(),
            input_max: net.input_max().to_vec(),
            target_min_rad: t_min,
            target_max_rad: t_max,
            w1,
            b1: net.b1().to_vec(),
            w2: net.w2().to_vec(),
            b2: net.b2(),
            provenance: serde_json::to_value(&model.provenance).unwrap_or(serde_json::Value::Null),
            input_lowpass: model.input_filter.map(|f| ExportedLowPass {
                time_constant_s: f.time_constant_s,
                sample_period_s: f.sample_period_s,
                alpha: f.alpha,
            }),
            blob_len: bytes.len(),
            blob: bytes,
            blob_crc32: crc,
            extrapolation_margin: net.extrapolation_margin(),
        }
    }

    /// Pretty JSON, newline-terminated.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("an export always serialises");
        s.push('\n');
        s
    }

    /// A C99 header. `source` (e.g. the blob's file name) goes into the leading comment; `prefix` is the
    /// identifier prefix (`insideout` gives `INSIDEOUT_INPUTS`, `insideout_w1`, …).
    pub fn to_c_header(&self, source: &str, prefix: &str) -> String {
        let lower = sanitize_identifier(prefix).to_ascii_lowercase();
        let upper = lower.to_ascii_uppercase();
        let mut s = String::new();
        let _ = writeln!(s, "/*");
        let _ = writeln!(
            s,
            " * Generated by insideout {} (`insideout export --format c-header`) from {}. Do not edit.",
            env!("CARGO_PKG_VERSION"),
            source.replace("*/", "* /")
        );
        let _ = writeln!(
            s,
            " * Sensory set: {} (code {}).",
            self.sensory_set, self.sensory_set_code
        );
        let _ = writeln!(s, " * Inputs, in order: {}.", self.input_columns.join(", "));
        let _ = writeln!(
            s,
            " * Network (SPEC §6.2-6.3): x_n = 2 (x - input_min) / (input_max - input_min) - 1;"
        );
        let _ = writeln!(
            s,
            " *   h = tanh(w1 x_n + b1) (w1 row-major, hidden x inputs); y_n = w2 . h + b2;"
        );
        let _ = writeln!(
            s,
            " *   angle_rad = (y_n + 1) (target_max_rad - target_min_rad) / 2 + target_min_rad."
        );
        let _ = writeln!(
            s,
            " * Provenance: {}",
            self.provenance.to_string().replace("*/", "* /")
        );
        let _ = writeln!(s, " */");
        let _ = writeln!(s, "#ifndef {upper}_MODEL_H");
        let _ = writeln!(s, "#define {upper}_MODEL_H\n");
        let _ = writeln!(s, "#include <stdint.h>\n");
        let _ = writeln!(s, "#define {upper}_SENSORY_SET_CODE {}", self.sensory_set_code);
        let _ = writeln!(s, "#define {upper}_INPUTS {}", self.inputs);
        let _ = writeln!(s, "#define {upper}_HIDDEN {}", self.hidden);
        let _ = writeln!(s, "#define {upper}_BLOB_LEN {}\n", self.blob.len());
        match &self.input_lowpass {
            Some(f) => {
                let _ = writeln!(
                    s,
                    "/* The network reads every input through a low-pass (estimator/BLOB.md, version 2), over the stream of\n \
                     * samples in order: y = x at the first sample, then y = y + ALPHA * (x - y) (tau = {} s at T = {} s). */",
                    f.time_constant_s, f.sample_period_s
                );
                let _ = writeln!(s, "#define {upper}_INPUT_LOWPASS 1");
                let _ = writeln!(s, "#define {upper}_INPUT_LOWPASS_ALPHA {}\n", c_float(f.alpha));
            }
            None => {
                let _ = writeln!(
                    s,
                    "/* The network reads its inputs as measured (no input low-pass). */"
                );
                let _ = writeln!(s, "#define {upper}_INPUT_LOWPASS 0\n");
            }
        }
        let float_array = |s: &mut String, name: &str, len: &str, values: &[f32]| {
            let _ = writeln!(s, "static const float {lower}_{name}[{len}] = {{");
            for chunk in values.chunks(6) {
                let items: Vec<String> = chunk.iter().map(|&v| c_float(v)).collect();
                let _ = writeln!(s, "    {},", items.join(", "));
            }
            let _ = writeln!(s, "}};\n");
        };
        float_array(&mut s, "input_min", &format!("{upper}_INPUTS"), &self.input_min);
        float_array(&mut s, "input_max", &format!("{upper}_INPUTS"), &self.input_max);
        let _ = writeln!(
            s,
            "static const float {lower}_target_min_rad = {};",
            c_float(self.target_min_rad)
        );
        let _ = writeln!(
            s,
            "static const float {lower}_target_max_rad = {};\n",
            c_float(self.target_max_rad)
        );
        float_array(
            &mut s,
            "w1",
            &format!("{upper}_HIDDEN * {upper}_INPUTS"),
            &self.w1,
        );
        float_array(&mut s, "b1", &format!("{upper}_HIDDEN"), &self.b1);
        float_array(&mut s, "w2", &format!("{upper}_HIDDEN"), &self.w2);
        let _ = writeln!(s, "static const float {lower}_b2 = {};\n", c_float(self.b2));
        let _ = writeln!(
            s,
            "/* The weight blob itself (estimator/BLOB.md), e.g. to flash into the blob region. */"
        );
        let _ = writeln!(s, "static const uint8_t {lower}_blob[{upper}_BLOB_LEN] = {{");
        for chunk in self.blob.chunks(12) {
            let items: Vec<String> = chunk.iter().map(|b| format!("0x{b:02x}")).collect();
            let _ = writeln!(s, "    {},", items.join(", "));
        }
        let _ = writeln!(s, "}};\n");
        let _ = writeln!(s, "#endif /* {upper}_MODEL_H */");
        s
    }
}

/// The error codes of the generated C estimator: the same numbers as the `ffi` surface's `INSIDEOUT_E_*`
/// (`estimator/include/insideout.h`).
const C_OK: i32 = 0;
const C_E_ARGUMENT: i32 = -1;
const C_E_NON_FINITE_INPUT: i32 = -9;
const C_E_NON_FINITE_OUTPUT: i32 = -10;

impl ExportedModel {
    /// A self-contained, header-only C99 estimator (`insideout export --format c`): the weights, the input scaling,
    /// the forward pass with the rational tanh, the extrapolation flag and the error checks of
    /// `estimator::Network::estimate`, in its evaluation order, and the input filter (checking its pointers and its
    /// sample before filtering, as the firmware does: a refused sample leaves the state alone), so that a C compiler that neither contracts
    /// `a * b + c` into an FMA (`-ffp-contract=off`) nor reassociates (no `-ffast-math`) gives the f32 bits of the
    /// Rust estimator. Needs `<stdint.h>` only (no libm, no libc calls).
    ///
    /// The scaling constants the Rust estimator computes when it loads a network (2 / (max − min) per input,
    /// (t_max − t_min) · 0.5, 1 + 2 · margin) are computed here, in f32 and in the same way, and written as literals.
    /// `source` goes into the leading comment; `prefix` is the identifier prefix (`insideout` gives
    /// `insideout_estimate`, `INSIDEOUT_INPUTS`, …).
    pub fn to_c_estimator(&self, source: &str, prefix: &str) -> String {
        let lower = sanitize_identifier(prefix).to_ascii_lowercase();
        let upper = lower.to_ascii_uppercase();
        let (r, h) = (self.inputs, self.hidden);
        let gain: Vec<f32> = self
            .input_min
            .iter()
            .zip(&self.input_max)
            .map(|(&min, &max)| 2.0_f32 / (max - min))
            .collect();
        let half_range = (self.target_max_rad - self.target_min_rad) * 0.5_f32;
        let margin = if self.extrapolation_margin >= 0.0 {
            self.extrapolation_margin
        } else {
            0.0
        };
        let limit = 1.0_f32 + 2.0_f32 * margin;
        let comment = |text: &str| text.replace("*/", "* /");

        let mut s = String::new();
        let w = &mut s;
        let _ = writeln!(
            w,
            "/*
 * Generated by insideout {version} (`insideout export --format c`) from {source}. Do not edit.
 *
 * A self-contained C99 joint-angle estimator (insideOut, SPEC 6.2-6.3): the network's weights, the input scaling,
 * the forward pass with the Rust estimator's rational tanh, and its extrapolation flag.
 * Header-only; needs <stdint.h> and nothing else (no libm, no libc calls, no Rust).
 *
 * Sensory set: {set} (code {code}). Inputs, in order:
{columns} *
 * Provenance: {provenance}
 *
 * Usage:
 *     static {lower}_input_filter_t filter;     (zeroed: a new stream of samples)
 *     float x[{upper}_INPUTS] = {{ ... }};        (the inputs above, in that order: rad, rad/s, N)
 *     float angle_rad;
 *     int extrapolating;
 *     if ({lower}_filter_inputs(&filter, x) == {upper}_OK      (the input low-pass, if any: every sample, in order)
 *         && {lower}_estimate(x, &angle_rad, &extrapolating) == {upper}_OK) use(angle_rad, extrapolating);
 *
 * Errors: both functions return {upper}_E_ARGUMENT for a NULL pointer and {upper}_E_NON_FINITE_INPUT for a NaN or
 * infinite input, and then write nothing. {lower}_filter_inputs checks the sample before filtering it, as the
 * firmware does: a refused sample leaves the filter state (and x) as they were, so the stream goes on with the next
 * finite sample exactly as though the refused one had never come.
 *
 * Bit-exactness: with the flags below this gives, on any IEEE-754 single-precision target (x86-64, Cortex-M4F),
 * the same f32 bits as the Rust `estimator::Network::estimate`:
 *   -ffp-contract=off   no fusing of a * b + c into an FMA (GCC's default in its GNU modes is to fuse, and the
 *                       Cortex-M4F has VFMA); clang also honours the STDC FP_CONTRACT pragma below;
 *   no -ffast-math, -Ofast, -funsafe-math-optimizations, -fassociative-math, -freciprocal-math or
 *                       -ffinite-math-only (checked: __FAST_MATH__ is an error);
 *   float evaluated in float (FLT_EVAL_METHOD 0: SSE on x86-64, the FPU on Arm hard float; on 32-bit x86 add
 *                       -msse2 -mfpmath=sse; -fexcess-precision=standard keeps any excess precision standard);
 *   subnormals kept: the FPU's flush-to-zero off (FPSCR.FZ = 0, the Cortex-M4F's reset default).
 * e.g. gcc -std=c99 -O2 -ffp-contract=off ...
 *      arm-none-eabi-gcc -std=c99 -O2 -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -ffp-contract=off
 */
#ifndef {upper}_ESTIMATOR_H
#define {upper}_ESTIMATOR_H

#include <stdint.h>

#if defined(__FAST_MATH__) && !defined({upper}_ALLOW_INEXACT)
#error \"{lower} estimator: -ffast-math changes the results; build without it (or define {upper}_ALLOW_INEXACT)\"
#endif
#if defined(__FLT_EVAL_METHOD__) && __FLT_EVAL_METHOD__ != 0 && __FLT_EVAL_METHOD__ != -1 && !defined({upper}_ALLOW_INEXACT)
#error \"{lower} estimator: float is evaluated in excess precision (FLT_EVAL_METHOD != 0); use -msse2 -mfpmath=sse\"
#endif

#define {upper}_SENSORY_SET_CODE {code}
#define {upper}_INPUTS {r}
#define {upper}_HIDDEN {h}

/* Return codes of {lower}_filter_inputs and {lower}_estimate (the numbers of the Rust estimator's C surface,
 * INSIDEOUT_E_*). */
#define {upper}_OK {C_OK}
#define {upper}_E_ARGUMENT ({C_E_ARGUMENT})            /* a null pointer */
#define {upper}_E_NON_FINITE_INPUT ({C_E_NON_FINITE_INPUT})     /* an input is NaN or infinite */
#define {upper}_E_NON_FINITE_OUTPUT ({C_E_NON_FINITE_OUTPUT})   /* finite but absurd inputs overflowed */
",
            version = env!("CARGO_PKG_VERSION"),
            source = comment(source),
            set = self.sensory_set,
            code = self.sensory_set_code,
            columns = self
                .input_columns
                .iter()
                .enumerate()
                .map(|(i, c)| format!(" *   [{i}] {}\n", comment(c)))
                .collect::<String>(),
            provenance = comment(&self.provenance.to_string()),
        );

        let list = |values: &[f32]| -> String {
            values
                .chunks(6)
                .map(|chunk| {
                    let items: Vec<String> = chunk.iter().map(|&v| c_float(v)).collect();
                    format!("    {},\n", items.join(", "))
                })
                .collect()
        };
        let _ = writeln!(
            w,
            "/* mapminmax of the inputs (SPEC 6.3): x_n = (x - input_min) * input_gain - 1, input_gain = 2 / (max - min)
 * computed in f32 as the Rust estimator does when it loads the network. An input is extrapolating when
 * |x_n| > 1 + 2 * margin = {limit_text} (margin {margin:?} of its babbled range). */
static const float {lower}_input_min[{upper}_INPUTS] = {{\n{min}}};
static const float {lower}_input_max[{upper}_INPUTS] = {{\n{max}}};
static const float {lower}_input_gain[{upper}_INPUTS] = {{\n{gain}}};
",
            min = list(&self.input_min),
            max = list(&self.input_max),
            gain = list(&gain),
            limit_text = if limit.is_finite() { c_float(limit) } else { "infinity (never)".to_string() },
        );
        let _ = writeln!(
            w,
            "/* Reverse mapminmax of the output: angle_rad = (y_n + 1) * target_half_range_rad + target_min_rad. */
static const float {lower}_target_min_rad = {t_min};
static const float {lower}_target_max_rad = {t_max};
static const float {lower}_target_half_range_rad = {half};
",
            t_min = c_float(self.target_min_rad),
            t_max = c_float(self.target_max_rad),
            half = c_float(half_range),
        );
        let _ = writeln!(
            w,
            "/* Hidden layer: a_j = b1[j] + w1[j][0] x_n[0] + ... (summed in input order), h_j = tanh(a_j). */
static const float {lower}_w1[{upper}_HIDDEN][{upper}_INPUTS] = {{"
        );
        for row in self.w1.chunks(r.max(1)) {
            let items: Vec<String> = row.iter().map(|&v| c_float(v)).collect();
            let _ = writeln!(w, "    {{ {} }},", items.join(", "));
        }
        let _ = writeln!(
            w,
            "}};
static const float {lower}_b1[{upper}_HIDDEN] = {{\n{b1}}};

/* Output: y_n = b2 + w2[0] h_0 + w2[1] h_1 + ... (summed in unit order). */
static const float {lower}_w2[{upper}_HIDDEN] = {{\n{w2}}};
static const float {lower}_b2 = {b2};
",
            b1 = list(&self.b1),
            w2 = list(&self.w2),
            b2 = c_float(self.b2),
        );

        // The extrapolation test: |v| <= limit, written without fabs (NaN fails it, as in Rust); with an infinite
        // limit only NaN fails.
        let within = if limit.is_finite() {
            format!("(v <= {l} && v >= -{l})", l = c_float(limit))
        } else {
            "(v == v)".to_string()
        };
        let [p0, p1, p2, p3, p4] = TANH_P.map(c_float);
        let [q0, q1, q2, q3, q4] = TANH_Q.map(c_float);
        let clamp = c_float(TANH_CLAMP);
        let (lowpass_doc, lowpass_flag, lowpass_body) = match &self.input_lowpass {
            Some(f) => (
                format!(
                    "The network was trained on inputs through a low-pass of tau = {} s at T = {} s (estimator/BLOB.md,\n \
                     * version 2): y = x at a stream's first sample, then y = y + alpha * (x - y), alpha = {}.",
                    f.time_constant_s,
                    f.sample_period_s,
                    c_float(f.alpha)
                ),
                1,
                format!(
                    "    for (i = 0; i < {upper}_INPUTS; i++) {{
        filter->y[i] = filter->started ? filter->y[i] + {alpha} * (x[i] - filter->y[i]) : x[i];
        x[i] = filter->y[i];
    }}
    filter->started = 1;",
                    alpha = c_float(f.alpha)
                ),
            ),
            None => (
                "The network reads its inputs as measured: this filter passes them unchanged.".to_string(),
                0,
                "    /* No low-pass: the checked sample passes as measured. */".to_string(),
            ),
        };
        let _ = writeln!(
            w,
            "/* Nonzero if x is neither NaN nor infinite (by its bits: no libm, and immune to -ffinite-math-only). */
static inline int {lower}_is_finite(float x)
{{
    union {{ float f; uint32_t u; }} bits;
    bits.f = x;
    return (bits.u & 0x7f800000u) != 0x7f800000u;
}}

/* Input filter. {lowpass_doc}
 * Keep one {lower}_input_filter_t per stream of samples, zeroed before its first sample (and to restart it), and
 * pass every sample through {lower}_filter_inputs, in order, before {lower}_estimate.
 * Returns {upper}_OK, having filtered x in place, or, writing nothing (neither x nor the filter state):
 * {upper}_E_ARGUMENT (filter or x NULL) or {upper}_E_NON_FINITE_INPUT (some x[i] NaN or infinite). The sample is
 * checked before it is filtered, as the firmware does, so a refused sample does not poison the state: the next
 * finite sample gives exactly what it would have given had the refused one never come. */
#define {upper}_INPUT_LOWPASS {lowpass_flag}
typedef struct {{
    float y[{upper}_INPUTS];
    int started;
}} {lower}_input_filter_t;

static inline int {lower}_filter_inputs({lower}_input_filter_t *filter, float x[{upper}_INPUTS])
{{
#ifdef __clang__
#pragma STDC FP_CONTRACT OFF
#endif
    int i;
    if (!filter || !x) {{
        return {upper}_E_ARGUMENT;
    }}
    for (i = 0; i < {upper}_INPUTS; i++) {{
        if (!{lower}_is_finite(x[i])) {{
            return {upper}_E_NON_FINITE_INPUT;
        }}
    }}
{lowpass_body}
    return {upper}_OK;
}}
"
        );
        let _ = writeln!(
            w,
            "/* tanh x ~ x P(x^2) / Q(x^2), degree (9, 8), max abs error 3.6e-7; +-1 beyond |x| > 9; NaN gives NaN. The Rust
 * estimator's `math::tanh_rational`, operation for operation (Horner's rule, then x * p / q). */
static inline float {lower}_tanh(float x)
{{
#ifdef __clang__
#pragma STDC FP_CONTRACT OFF
#endif
    float s, p, q;
    if (x > {clamp} || x < -{clamp}) {{
        return x > 0.0f ? 1.0f : -1.0f;
    }}
    s = x * x;
    p = ((({p4} * s + {p3}) * s + {p2}) * s + {p1}) * s + {p0};
    q = ((({q4} * s + {q3}) * s + {q2}) * s + {q1}) * s + {q0};
    return x * p / q;
}}

/* Estimates the joint angle (rad, absolute: pi is upright) from the {r} inputs in the order above.
 * Returns {upper}_OK and writes *joint_angle_rad and *extrapolating (1 if some input lies more than the margin
 * beyond its babbled range: the estimate is given, but its error grows; extrapolating may be NULL), or returns
 * {upper}_E_NON_FINITE_INPUT (a NaN or infinite input), {upper}_E_NON_FINITE_OUTPUT (finite inputs so absurd that
 * the arithmetic overflowed) or {upper}_E_ARGUMENT (inputs or joint_angle_rad NULL) and writes nothing.
 * The Rust estimator's evaluation order: scale every input; then for each hidden unit j in order, a = b1[j],
 * a += w1[j][i] * x_n[i] for i in order, y_n += w2[j] * tanh(a) starting from y_n = b2; then
 * (y_n + 1) * half_range + target_min. Every operation rounds to float. */
static inline int {lower}_estimate(const float inputs[{upper}_INPUTS], float *joint_angle_rad, int *extrapolating)
{{
#ifdef __clang__
#pragma STDC FP_CONTRACT OFF
#endif
    float scaled[{upper}_INPUTS];
    float out, angle;
    int within = 1;
    int i, j;
    if (!inputs || !joint_angle_rad) {{
        return {upper}_E_ARGUMENT;
    }}
    for (i = 0; i < {upper}_INPUTS; i++) {{
        const float v = (inputs[i] - {lower}_input_min[i]) * {lower}_input_gain[i] - 1.0f;
        within &= {within};
        scaled[i] = v;
    }}
    if (!within) {{
        /* Only now look for a NaN or infinite input (each fails the range test above). */
        for (i = 0; i < {upper}_INPUTS; i++) {{
            if (!{lower}_is_finite(inputs[i])) {{
                return {upper}_E_NON_FINITE_INPUT;
            }}
        }}
    }}
    out = {lower}_b2;
    for (j = 0; j < {upper}_HIDDEN; j++) {{
        float a = {lower}_b1[j];
        for (i = 0; i < {upper}_INPUTS; i++) {{
            a += {lower}_w1[j][i] * scaled[i];
        }}
        out += {lower}_w2[j] * {lower}_tanh(a);
    }}
    angle = (out + 1.0f) * {lower}_target_half_range_rad + {lower}_target_min_rad;
    if (!{lower}_is_finite(angle)) {{
        return {upper}_E_NON_FINITE_OUTPUT;
    }}
    *joint_angle_rad = angle;
    if (extrapolating) {{
        *extrapolating = !within;
    }}
    return {upper}_OK;
}}

#endif /* {upper}_ESTIMATOR_H */"
        );
        s
    }
}

/// A C float literal that parses back to exactly `v` (shortest round-trip digits, `f` suffix).
fn c_float(v: f32) -> String {
    let mut text = format!("{v:e}");
    if !text.contains('.') {
        // "1e0" → "1.0e0": valid either way in C, but clearer.
        if let Some(pos) = text.find('e') {
            text.insert_str(pos, ".0");
        }
    }
    text.push('f');
    text
}

/// `prefix` reduced to a C identifier (letters, digits, `_`; not starting with a digit).
fn sanitize_identifier(prefix: &str) -> String {
    let mut out: String = prefix
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if out.is_empty() || out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert(0, '_');
    }
    out
}

#[cfg(test)]
mod tests;
