use super::*;

fn sample() -> ExportedModel {
    ExportedModel {
        export_format_version: EXPORT_FORMAT_VERSION,
        sensory_set: "motor-pos-vel".into(),
        sensory_set_code: 2,
        input_columns: vec!["a".into(), "b".into()],
        inputs: 2,
        hidden: 3,
        input_min: vec![-1.5, 0.0],
        input_max: vec![2.0, 1e-7],
        target_min_rad: std::f32::consts::FRAC_PI_2,
        target_max_rad: 3.0 * std::f32::consts::FRAC_PI_2,
        w1: vec![0.1, -0.2, 0.3, 0.4, 1.0 / 3.0, -1e-30],
        b1: vec![0.0, 1.0, -1.0],
        w2: vec![0.5, 0.25, -0.125],
        b2: 0.01,
        provenance: serde_json::json!({"seed": 7}),
        input_lowpass: None,
        blob: vec![0x49, 0x4f, 0xff, 0x00],
        blob_len: 4,
        blob_crc32: None,
        extrapolation_margin: estimator::DEFAULT_EXTRAPOLATION_MARGIN,
    }
}

#[test]
fn c_float_literals_round_trip() {
    for v in [
        0.0_f32,
        1.0,
        -2.5,
        1.0 / 3.0,
        1e-30,
        f32::MAX,
        f32::MIN_POSITIVE,
        123456.78,
    ] {
        let lit = c_float(v);
        assert!(lit.ends_with('f'));
        let parsed: f32 = lit.trim_end_matches('f').parse().unwrap();
        assert_eq!(parsed.to_bits(), v.to_bits(), "{lit}");
    }
}

#[test]
fn json_export_holds_every_weight() {
    let m = sample();
    let v: serde_json::Value = serde_json::from_str(&m.to_json()).unwrap();
    assert_eq!(v["w1"].as_array().unwrap().len(), 6);
    assert_eq!(v["w1"][4].as_f64().unwrap() as f32, 1.0 / 3.0);
    assert_eq!(v["hidden"], 3);
    assert_eq!(v["provenance"]["seed"], 7);
    assert_eq!(v["sensory_set"], "motor-pos-vel");
}

#[test]
fn the_input_low_pass_is_exported_to_json_and_both_c_headers() {
    let plain = sample();
    assert!(plain.to_json().contains("\"input_lowpass\": null"));
    assert!(plain
        .to_c_header("x", "insideout")
        .contains("#define INSIDEOUT_INPUT_LOWPASS 0"));
    let c = plain.to_c_estimator("x", "insideout");
    assert!(
        c.contains("#define INSIDEOUT_INPUT_LOWPASS 0")
            && c.contains("/* No low-pass: the checked sample passes as measured. */")
    );
    let mut filtered = sample();
    filtered.input_lowpass = Some(ExportedLowPass {
        time_constant_s: 1.5e-3,
        sample_period_s: 1e-3,
        alpha: 0.4865829,
    });
    let json: serde_json::Value = serde_json::from_str(&filtered.to_json()).unwrap();
    assert_eq!(json["input_lowpass"]["alpha"].as_f64().unwrap() as f32, 0.4865829);
    let h = filtered.to_c_header("x", "insideout");
    assert!(h.contains("#define INSIDEOUT_INPUT_LOWPASS 1"));
    assert!(
        h.contains("#define INSIDEOUT_INPUT_LOWPASS_ALPHA 4.865829e-1f"),
        "{h}"
    );
    let c = filtered.to_c_estimator("x", "my-net");
    assert!(c.contains("#define MY_NET_INPUT_LOWPASS 1"));
    assert!(c.contains(
        "static inline int my_net_filter_inputs(my_net_input_filter_t *filter, float x[MY_NET_INPUTS])"
    ));
    assert!(
        c.contains("filter->y[i] + 4.865829e-1f * (x[i] - filter->y[i])"),
        "{c}"
    );
}

/// The generated filter refuses a null pointer and a non-finite sample before it touches the state (the
/// behaviour itself is run in `tests/tests/c_export.rs`).
#[test]
fn the_c_filter_checks_its_pointers_and_its_sample_before_filtering() {
    let mut filtered = sample();
    filtered.input_lowpass = Some(ExportedLowPass {
        time_constant_s: 1.5e-3,
        sample_period_s: 1e-3,
        alpha: 0.4865829,
    });
    for model in [sample(), filtered] {
        let c = model.to_c_estimator("x", "p");
        let start = c
            .find("static inline int p_filter_inputs(p_input_filter_t *filter, float x[P_INPUTS])")
            .expect("the filter returns a code");
        let body = &c[start..start + c[start..].find("\n}\n").expect("the function ends")];
        let at = |text: &str| body.find(text).unwrap_or_else(|| panic!("no {text:?} in {body}"));
        let null = at("if (!filter || !x) {\n        return P_E_ARGUMENT;");
        let finite = at("if (!p_is_finite(x[i])) {\n            return P_E_NON_FINITE_INPUT;");
        assert!(null < finite);
        if model.input_lowpass.is_some() {
            assert!(finite < at("filter->y[i] = filter->started"));
            assert!(finite < at("filter->started = 1;"));
        } else {
            assert!(!body.contains("filter->"), "{body}");
        }
        assert!(body.trim_end().ends_with("return P_OK;"), "{body}");
        assert!(c.find("static inline int p_is_finite(float x)").unwrap() < start);
        assert!(c.contains("a refused sample does not poison the state"));
    }
}

#[test]
fn c_header_has_defines_arrays_and_blob() {
    let h = sample().to_c_header("model.postcard", "insideout");
    assert!(h.contains("#define INSIDEOUT_INPUTS 2"));
    assert!(h.contains("#define INSIDEOUT_HIDDEN 3"));
    assert!(h.contains("#define INSIDEOUT_BLOB_LEN 4"));
    assert!(h.contains("static const float insideout_w1[INSIDEOUT_HIDDEN * INSIDEOUT_INPUTS] = {"));
    assert!(h.contains("0x49, 0x4f, 0xff, 0x00,"));
    assert!(h.contains("static const float insideout_b2 = 1.0e-2f;"), "{h}");
    assert!(h.trim_end().ends_with("#endif /* INSIDEOUT_MODEL_H */"));
}

/// The estimator's coefficients in the C estimator's operation order give its rational tanh, bit for bit.
#[test]
fn replica_tanh_matches_the_estimator() {
    // The C form of `x.abs() > 9`, which NaN fails (a range's `contains` would not).
    #[allow(clippy::manual_range_contains)]
    let replica = |x: f32| -> f32 {
        if x > TANH_CLAMP || x < -TANH_CLAMP {
            return if x > 0.0 { 1.0 } else { -1.0 };
        }
        let s = x * x;
        let [p0, p1, p2, p3, p4] = TANH_P;
        let [q0, q1, q2, q3, q4] = TANH_Q;
        let p = (((p4 * s + p3) * s + p2) * s + p1) * s + p0;
        let q = (((q4 * s + q3) * s + q2) * s + q1) * s + q0;
        x * p / q
    };
    for k in -200_000..=200_000_i32 {
        let x = k as f32 / 16_384.0;
        assert_eq!(
            replica(x).to_bits(),
            estimator::math::tanh_rational(x).to_bits(),
            "x = {x}"
        );
    }
    for x in [
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::MAX,
        9.0,
        -9.0,
        9.000001,
        1e-40,
        -0.0,
    ] {
        assert_eq!(
            replica(x).to_bits(),
            estimator::math::tanh_rational(x).to_bits(),
            "x = {x}"
        );
    }
    assert!(replica(f32::NAN).is_nan());
    for v in TANH_P.iter().chain(&TANH_Q) {
        let lit = c_float(*v);
        assert_eq!(
            lit.trim_end_matches('f').parse::<f32>().unwrap().to_bits(),
            v.to_bits()
        );
    }
}

#[test]
fn c_estimator_is_self_contained_and_prefixed() {
    let h = sample().to_c_estimator("model.postcard", "my-model");
    assert!(h.contains("#ifndef MY_MODEL_ESTIMATOR_H"));
    assert!(h.contains("#define MY_MODEL_INPUTS 2"));
    assert!(h.contains("#define MY_MODEL_HIDDEN 3"));
    assert!(h.contains("#define MY_MODEL_E_NON_FINITE_INPUT (-9)"));
    assert!(h.contains(
        "static inline int my_model_estimate(const float inputs[MY_MODEL_INPUTS], float *joint_angle_rad, \
         int *extrapolating)"
    ));
    assert!(h.contains("static const float my_model_w1[MY_MODEL_HIDDEN][MY_MODEL_INPUTS] = {"));
    assert!(h.contains("    { 3.0e-1f, 4.0e-1f },"), "{h}");
    // The gain and half range as the estimator computes them at load, in f32.
    assert!(h.contains(&c_float(2.0_f32 / (2.0 - -1.5))));
    let half = (3.0 * std::f32::consts::FRAC_PI_2 - std::f32::consts::FRAC_PI_2) * 0.5;
    assert!(h.contains(&format!("my_model_target_half_range_rad = {};", c_float(half))));
    assert!(h.contains("(v <= 1.1e0f && v >= -1.1e0f)"));
    // Only <stdint.h>: no libm, no libc.
    let includes: Vec<&str> = h.lines().filter(|l| l.starts_with("#include")).collect();
    assert_eq!(includes, ["#include <stdint.h>"]);
    assert!(!h.contains("fabs") && !h.contains("tanhf") && !h.contains("isfinite"));
    assert!(h.trim_end().ends_with("#endif /* MY_MODEL_ESTIMATOR_H */"));
    // An infinite margin never flags (only a NaN scaled input, as `abs() <= inf` in Rust).
    let never = ExportedModel {
        extrapolation_margin: f32::INFINITY,
        ..sample()
    };
    assert!(never.to_c_estimator("x", "p").contains("within &= (v == v);"));
}

#[test]
fn identifier_prefix_is_sanitized() {
    assert_eq!(sanitize_identifier("my-model.v2"), "my_model_v2");
    assert_eq!(sanitize_identifier("3d"), "_3d");
}
