//! `insideout export --format c` through the binary: the golden blob's C estimator compiles without a warning and
//! estimates what the Rust estimator does. (The bit-for-bit check against the `fast-tanh` estimator over the four
//! test movements is `tests/tests/c_export.rs`; this package's estimator uses libm's tanh, so here the two agree to
//! within the rational tanh's error.)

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
    let angle: f32 = fields[1].parse().unwrap();
    assert!(
        (angle - want.joint_angle_rad).abs() < 1e-5,
        "C {angle} vs Rust {want:?}"
    );
    assert_eq!(fields[2], if want.extrapolating { "1" } else { "0" });
    assert_eq!(fields[3], "-9", "a NaN input is refused");
}
