//! `insideout export --format c` through the binary: the golden blob's C estimator compiles without a warning and
//! estimates what the Rust estimator does, to the bit. (The check over the four test movements and the other paths
//! is `tests/tests/c_export.rs`.)

use std::path::{Path, PathBuf};
use std::process::Command;

fn golden_blob() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../estimator/tests/fixtures/golden-v1.blob")
}

fn c_compiler() -> Option<String> {
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".to_string());
    Command::new(&cc)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
        .then_some(cc)
}

#[test]
fn c_export_of_the_golden_blob_compiles_and_estimates() {
    let dir = tempfile::tempdir().unwrap();
    let header = dir.path().join("golden_estimator.h");
    let o = Command::new(env!("CARGO_BIN_EXE_insideout"))
        .args([
            "export",
            golden_blob().to_str().unwrap(),
            "--format",
            "c",
            "--prefix",
            "golden",
            "--out",
        ])
        .arg(&header)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&header).unwrap();
    assert!(text.contains("#define GOLDEN_INPUTS 6") && text.contains("#define GOLDEN_HIDDEN 15"));
    assert!(text.contains("static inline int golden_estimate(const float inputs[GOLDEN_INPUTS]"));
    assert!(text.contains("from golden-v1.blob"));

    let bytes = std::fs::read(golden_blob()).unwrap();
    let model: trainer::HostModel = estimator::decode(&bytes).unwrap();
    let x = [0.5_f32, 0.25, 1.0, -0.5, 2.0, 3.0];
    let want = model.network.estimate(&x).unwrap();

    let Some(cc) = c_compiler() else {
        eprintln!("no C compiler (cc, or $CC): the compile check is skipped");
        return;
    };
    let program = dir.path().join("main.c");
    std::fs::write(
        &program,
        r#"#include <stdio.h>
#include "golden_estimator.h"
int main(void)
{
    const float x[GOLDEN_INPUTS] = { 0.5f, 0.25f, 1.0f, -0.5f, 2.0f, 3.0f };
    const float bad[GOLDEN_INPUTS] = { 0.5f, 0.25f, 1.0f, -0.5f, 2.0f, 0.0f / 0.0f };
    float angle = 0.0f;
    int extrapolating = -1;
    int code = golden_estimate(x, &angle, &extrapolating);
    printf("%d %.9g %d %d\n", code, (double)angle, extrapolating, golden_estimate(bad, &angle, &extrapolating));
    return 0;
}
"#,
    )
    .unwrap();
    let exe = dir.path().join("main");
    let o = Command::new(&cc)
        .args([
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-O2",
            "-ffp-contract=off",
            "-o",
        ])
        .arg(&exe)
        .arg(&program)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new(&exe).output().unwrap();
    let out = String::from_utf8(o.stdout).unwrap();
    let fields: Vec<&str> = out.split_whitespace().collect();
    assert_eq!(fields.len(), 4, "{out}");
    assert_eq!(fields[0], "0");
    // %.9g gives back the f32 exactly.
    let angle: f32 = fields[1].parse().unwrap();
    assert_eq!(
        angle.to_bits(),
        want.joint_angle_rad.to_bits(),
        "C {angle} vs Rust {want:?}"
    );
    assert_eq!(fields[2], if want.extrapolating { "1" } else { "0" });
    assert_eq!(fields[3], "-9", "a NaN input is refused");
}

fn golden_v2_blob() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../estimator/tests/fixtures/golden-v2.blob")
}

/// The golden network behind its input low-pass (golden-v2), exported through the binary: `golden_filter_inputs`
/// returns −1 for a NULL filter or sample (the Rust FFI's code; it used to dereference them) and −9 for a NaN or
/// infinite sample, writing nothing, so a stream with refused samples in between gives, on every finite sample,
/// exactly the bits of the same stream without them, and its filtered inputs are the Rust filter's, bit for bit.
#[test]
fn c_export_filter_refuses_null_and_non_finite_samples_without_poisoning_the_stream() {
    let dir = tempfile::tempdir().unwrap();
    let header = dir.path().join("golden_estimator.h");
    let o = Command::new(env!("CARGO_BIN_EXE_insideout"))
        .arg("export")
        .arg(golden_v2_blob())
        .args(["--format", "c", "--prefix", "golden", "--out"])
        .arg(&header)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&header).unwrap();
    assert!(text.contains("#define GOLDEN_INPUT_LOWPASS 1"));
    assert!(text.contains("static inline int golden_filter_inputs(golden_input_filter_t *filter"));

    let model: trainer::HostModel = estimator::decode(&std::fs::read(golden_v2_blob()).unwrap()).unwrap();
    assert!(model.input_filter.is_some());
    let (min, max) = (model.network.input_min(), model.network.input_max());
    let rows: Vec<Vec<f32>> = (0..24)
        .map(|k| {
            (0..6)
                .map(|i| min[i] + (max[i] - min[i]) * ((k * 7 + i * 5) % 13) as f32 / 12.0)
                .collect()
        })
        .collect();
    let Some(cc) = c_compiler() else {
        eprintln!("no C compiler (cc, or $CC): the check is skipped");
        return;
    };
    let literals: Vec<String> = rows
        .iter()
        .map(|r| {
            let items: Vec<String> = r.iter().map(|v| format!("{v:e}f")).collect();
            format!("    {{ {} }},", items.join(", "))
        })
        .collect();
    let program = dir.path().join("filter.c");
    std::fs::write(
        &program,
        format!(
            r#"#include <stdio.h>
#include <string.h>
#include <stdint.h>
#include "golden_estimator.h"
#define ROWS {n}
static const float rows[ROWS][GOLDEN_INPUTS] = {{
{literals}
}};
static unsigned bits(float v) {{ uint32_t u; memcpy(&u, &v, sizeof u); return (unsigned)u; }}
/* Runs the rows as one stream; with `refused`, a NaN or infinite sample comes before every third row (the first
 * row's included). Prints a line per call. */
static void run(char tag, int refused)
{{
    golden_input_filter_t filter, before;
    float zero = 0.0f;
    int k, i;
    memset(&filter, 0, sizeof filter);
    for (k = 0; k < ROWS; k++) {{
        float x[GOLDEN_INPUTS], angle = 0.0f;
        int extrapolating = -1, code;
        if (refused && k % 3 == 0) {{
            float bad[GOLDEN_INPUTS];
            memcpy(bad, rows[k], sizeof bad);
            bad[k % GOLDEN_INPUTS] = k % 2 ? 1.0f / zero : zero / zero;
            memcpy(&before, &filter, sizeof filter);
            code = golden_filter_inputs(&filter, bad);
            printf("refused %d %d %d\n", code, memcmp(&before, &filter, sizeof filter) == 0,
                   memcmp(bad, rows[k], sizeof bad) != 0 && bad[k % GOLDEN_INPUTS] != 0.0f);
        }}
        memcpy(x, rows[k], sizeof x);
        code = golden_filter_inputs(&filter, x);
        printf("%c %d %d", tag, k, code);
        for (i = 0; i < GOLDEN_INPUTS; i++) printf(" %08x", bits(x[i]));
        code = golden_estimate(x, &angle, &extrapolating);
        printf(" %d %08x %d\n", code, bits(angle), extrapolating);
    }}
}}
int main(void)
{{
    golden_input_filter_t filter;
    float x[GOLDEN_INPUTS] = {{ 0.0f }};
    memset(&filter, 0, sizeof filter);
    printf("null %d %d\n", golden_filter_inputs(NULL, x), golden_filter_inputs(&filter, NULL));
    run('A', 1);
    run('B', 0);
    return 0;
}}
"#,
            n = rows.len(),
            literals = literals.join("\n"),
        ),
    )
    .unwrap();
    let exe = dir.path().join("filter");
    let o = Command::new(&cc)
        .args([
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-O2",
            "-ffp-contract=off",
            "-o",
        ])
        .arg(&exe)
        .arg(&program)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new(&exe).output().unwrap();
    assert!(
        o.status.success(),
        "the C program failed (a NULL dereferenced?): {}",
        o.status
    );
    let out = String::from_utf8(o.stdout).unwrap();
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(
        lines[0], "null -1 -1",
        "filter(NULL, x) and filter(&filter, NULL)"
    );
    let refused: Vec<&str> = lines
        .iter()
        .copied()
        .filter(|l| l.starts_with("refused"))
        .collect();
    assert_eq!(refused.len(), 8, "{out}");
    assert!(
        refused.iter().all(|l| *l == "refused -9 1 1"),
        "a NaN or infinite sample is refused with -9 and leaves the state alone: {refused:?}"
    );
    let stream = |tag: &str| -> Vec<String> {
        lines
            .iter()
            .filter_map(|l| l.strip_prefix(tag))
            .map(str::to_string)
            .collect()
    };
    let (with_refused, without) = (stream("A "), stream("B "));
    assert_eq!(with_refused.len(), rows.len());
    assert_eq!(
        with_refused, without,
        "the finite samples after refused ones are not those of the stream without them"
    );
    let mut filter = model.input_filter_state();
    for (k, (line, row)) in without.iter().zip(&rows).enumerate() {
        let mut frame = row.clone();
        filter.apply(&mut frame);
        let fields: Vec<&str> = line.split_whitespace().collect();
        assert_eq!((fields[0], fields[1]), (k.to_string().as_str(), "0"), "{line}");
        let got: Vec<u32> = fields[2..8]
            .iter()
            .map(|w| u32::from_str_radix(w, 16).unwrap())
            .collect();
        let want: Vec<u32> = frame.iter().map(|v| v.to_bits()).collect();
        assert_eq!(got, want, "row {k}: the C filter is not the Rust one");
        let e = model.network.estimate(&frame).unwrap();
        assert_eq!(fields[8], "0", "{line}");
        let angle = f32::from_bits(u32::from_str_radix(fields[9], 16).unwrap());
        assert_eq!(
            angle.to_bits(),
            e.joint_angle_rad.to_bits(),
            "row {k}: C {angle} vs Rust {e:?}"
        );
    }
}
