//! The C sides of the estimate paths, on the host: the exported C estimator (`insideout export --format c`) and the
//! estimator's C library (`estimator/ffi-staticlib`, header `estimator/include/insideout.h`), each compiled by the
//! host's C compiler (`$CC`, else `cc`) with a driver that streams rows through it and writes its answers.
//!
//! Rows go in as `u32 rows, u32 inputs`, then `rows × inputs` f32 (little-endian, [`write_rows`]); the answers come
//! back per row as `i32 code, u32 angle bits, i32 extrapolating` ([`CAnswer`]). Each run is one stream: the input
//! filter starts afresh at its first row.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crate::workspace_root;

/// The flags the exported header documents as keeping the bits, with every warning an error.
pub const C_FLAGS: &[&str] = &[
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-Wpedantic",
    "-Wdouble-promotion",
    "-Wshadow",
    "-ffp-contract=off",
];

/// The driver of an exported header, its prefix given by `-DPREFIX_…` macros ([`run_exported`]).
pub const EXPORT_DRIVER: &str = r#"#include <stdio.h>
#include <stdint.h>
#include <string.h>
#include PREFIXED_HEADER

int main(int argc, char **argv)
{
    FILE *in, *out;
    uint32_t header[2], row;
    if (argc != 3) return 2;
    in = fopen(argv[1], "rb");
    out = fopen(argv[2], "wb");
    if (!in || !out) return 3;
    if (fread(header, sizeof header, 1, in) != 1 || header[1] != PREFIX_INPUTS) return 4;
    PREFIX_FILTER_T filter;
    memset(&filter, 0, sizeof filter);
    for (row = 0; row < header[0]; row++) {
        float x[PREFIX_INPUTS];
        float angle = 0.0f;
        int extrapolating = -1;
        int32_t record[3];
        uint32_t bits;
        if (fread(x, sizeof x, 1, in) != 1) return 5;
        PREFIX_FILTER(&filter, x);
        record[0] = (int32_t)PREFIX_ESTIMATE(x, &angle, &extrapolating);
        memcpy(&bits, &angle, sizeof bits);
        record[1] = (int32_t)bits;
        record[2] = (int32_t)extrapolating;
        if (fwrite(record, sizeof record, 1, out) != 1) return 6;
    }
    return fclose(out) == 0 ? 0 : 7;
}
"#;

/// The driver of the C library: decodes the blob file given first, then filters and estimates every row as a C
/// firmware would (`insideout_filter_inputs`, then `insideout_estimate`).
pub const FFI_DRIVER: &str = r#"#include <stdio.h>
#include <stdint.h>
#include <string.h>
#include "insideout.h"

static _Alignas(8) uint8_t model[INSIDEOUT_MODEL_STORAGE];
static uint8_t blob[4096];

int main(int argc, char **argv)
{
    FILE *b, *in, *out;
    size_t blob_len;
    uint32_t header[2], row;
    float state[6] = {0}, x[6];
    uint8_t started = 0;
    if (argc != 4) return 2;
    b = fopen(argv[1], "rb");
    in = fopen(argv[2], "rb");
    out = fopen(argv[3], "wb");
    if (!b || !in || !out) return 3;
    blob_len = fread(blob, 1, sizeof blob, b);
    if (insideout_model_size() > sizeof model) return 4;
    if (insideout_decode(blob, blob_len, model, sizeof model) != INSIDEOUT_OK) return 5;
    if (fread(header, sizeof header, 1, in) != 1 || header[1] > 6) return 6;
    for (row = 0; row < header[0]; row++) {
        insideout_estimate_t e;
        int32_t record[3];
        uint32_t bits;
        memset(&e, 0, sizeof e);
        if (fread(x, sizeof(float), header[1], in) != header[1]) return 7;
        record[0] = insideout_filter_inputs(model, state, &started, x, header[1]);
        if (record[0] == INSIDEOUT_OK) record[0] = insideout_estimate(model, x, header[1], &e);
        memcpy(&bits, &e.joint_angle_rad, sizeof bits);
        record[1] = (int32_t)bits;
        record[2] = (int32_t)e.extrapolating;
        if (fwrite(record, sizeof record, 1, out) != 1) return 8;
    }
    return fclose(out) == 0 ? 0 : 9;
}
"#;

/// One row's answer from a driver: the function's return code (0, or the C surface's negative codes: −9 for a
/// non-finite input, −10 for a non-finite output), the angle's f32 bits and the extrapolation flag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CAnswer {
    /// The return code.
    pub code: i32,
    /// The f32 bits of the joint angle (rad).
    pub angle_bits: u32,
    /// The extrapolation flag (0 or 1).
    pub extrapolating: i32,
}

/// The host's C compiler (`$CC`, else `cc`); panics if it does not run.
pub fn c_compiler() -> String {
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".to_string());
    let ok = Command::new(&cc)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(ok, "no C compiler `{cc}` (set CC): the C paths cannot be checked");
    cc
}

/// Writes `rows` (each of `inputs` values) as a driver reads them.
pub fn write_rows(path: &Path, inputs: usize, rows: &[Vec<f32>]) {
    let mut bytes = Vec::with_capacity(8 + rows.len() * inputs * 4);
    bytes.extend_from_slice(&(rows.len() as u32).to_le_bytes());
    bytes.extend_from_slice(&(inputs as u32).to_le_bytes());
    for row in rows {
        assert_eq!(row.len(), inputs);
        for v in row {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    std::fs::write(path, bytes).expect("write the input rows");
}

/// Reads a driver's answers, one per row of `rows` rows.
pub fn read_answers(path: &Path, rows: usize) -> Vec<CAnswer> {
    let bytes = std::fs::read(path).expect("read the C answers");
    assert_eq!(bytes.len(), rows * 12, "one answer per row");
    bytes
        .chunks_exact(12)
        .map(|r| {
            let word = |k: usize| [r[k], r[k + 1], r[k + 2], r[k + 3]];
            CAnswer {
                code: i32::from_le_bytes(word(0)),
                angle_bits: u32::from_le_bytes(word(4)),
                extrapolating: i32::from_le_bytes(word(8)),
            }
        })
        .collect()
}

/// Compiles `source` (with `flags`, then `link` after it) into `exe`; panics with the compiler's message if it fails.
pub fn compile(source: &Path, exe: &Path, flags: &[String], link: &[String]) {
    let cc = c_compiler();
    let output = Command::new(&cc)
        .args(C_FLAGS)
        .args(flags)
        .arg(source)
        .args(link)
        .arg("-o")
        .arg(exe)
        .output()
        .expect("run the C compiler");
    assert!(
        output.status.success(),
        "{cc} {flags:?} failed on {}:\n{}",
        source.display(),
        String::from_utf8_lossy(&output.stderr)
    );
}

/// Runs `exe` with `args` (its last argument the answers file); panics if it fails.
fn run(exe: &Path, args: &[&Path]) {
    let status = Command::new(exe).args(args).status().expect("run the C driver");
    assert!(
        status.success(),
        "the C driver {} failed: {status}",
        exe.display()
    );
}

/// Compiles [`EXPORT_DRIVER`] against the exported `header` (identifier prefix `prefix`, lower case) with `extra`
/// flags in `dir`, runs it on `rows` as one stream and returns its answers.
pub fn run_exported(
    dir: &Path,
    name: &str,
    header: &Path,
    prefix: &str,
    inputs: usize,
    rows: &[Vec<f32>],
    extra: &[&str],
) -> Vec<CAnswer> {
    let driver = dir.join(format!("{name}-driver.c"));
    std::fs::write(&driver, EXPORT_DRIVER).expect("write the driver");
    let exe = dir.join(format!("{name}{}", extra.concat()));
    let upper = prefix.to_ascii_uppercase();
    let mut flags: Vec<String> = extra.iter().map(|f| f.to_string()).collect();
    flags.extend([
        format!("-DPREFIXED_HEADER=\"{}\"", header.display()),
        format!("-DPREFIX_INPUTS={upper}_INPUTS"),
        format!("-DPREFIX_ESTIMATE={prefix}_estimate"),
        format!("-DPREFIX_FILTER_T={prefix}_input_filter_t"),
        format!("-DPREFIX_FILTER={prefix}_filter_inputs"),
    ]);
    compile(&driver, &exe, &flags, &[]);
    let (input, answers) = (dir.join(format!("{name}.rows")), dir.join(format!("{name}.out")));
    write_rows(&input, inputs, rows);
    run(&exe, &[&input, &answers]);
    read_answers(&answers, rows.len())
}

/// Builds the C library for the host (`cargo build --release --locked --manifest-path
/// estimator/ffi-staticlib/Cargo.toml`, a nested cargo into `target/ffi-staticlib`, its own target directory so
/// that it never waits on the outer build's lock) and returns the path of `libinsideout_estimator.a`.
pub fn build_ffi_staticlib() -> PathBuf {
    let root = workspace_root();
    let target_dir = root.join("target").join("ffi-staticlib");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let output = Command::new(cargo)
        .current_dir(&root)
        .args(["build", "--release", "--locked", "-q", "--manifest-path"])
        .arg(root.join("estimator/ffi-staticlib/Cargo.toml"))
        .env("CARGO_TARGET_DIR", &target_dir)
        .stdin(Stdio::null())
        .output()
        .expect("run cargo");
    assert!(
        output.status.success(),
        "building estimator/ffi-staticlib failed:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let lib = target_dir.join("release").join("libinsideout_estimator.a");
    assert!(lib.is_file(), "{} was not built", lib.display());
    lib
}

/// Compiles [`FFI_DRIVER`] in `dir` against the C library `lib` (from [`build_ffi_staticlib`]), runs it on the
/// blob at `blob` and `rows` as one stream and returns its answers.
pub fn run_ffi(
    dir: &Path,
    name: &str,
    lib: &Path,
    blob: &Path,
    inputs: usize,
    rows: &[Vec<f32>],
) -> Vec<CAnswer> {
    let driver = dir.join(format!("{name}-ffi-driver.c"));
    std::fs::write(&driver, FFI_DRIVER).expect("write the driver");
    let exe = dir.join(format!("{name}-ffi"));
    let include = workspace_root().join("estimator").join("include");
    // C11 for `_Alignas` (the header's own usage example); the library needs nothing from libc but memcpy/memset.
    let flags = [
        format!("-I{}", include.display()),
        "-std=c11".to_string(),
        "-O2".to_string(),
    ];
    compile(&driver, &exe, &flags, &[lib.display().to_string()]);
    let (input, answers) = (
        dir.join(format!("{name}-ffi.rows")),
        dir.join(format!("{name}-ffi.out")),
    );
    write_rows(&input, inputs, rows);
    run(&exe, &[blob, &input, &answers]);
    read_answers(&answers, rows.len())
}

/// The Rust host estimator's answers on `rows` as one stream (through the model's input filter, which starts
/// afresh at the first row), in the drivers' form: what every other path must give, bit for bit.
pub fn host_answers(model: &crate::fixtures::HostModel, rows: &[Vec<f32>]) -> Vec<CAnswer> {
    let mut filter = model.input_filter_state();
    rows.iter()
        .map(|row| {
            let mut frame = row.clone();
            if !frame.iter().all(|x| x.is_finite()) {
                return CAnswer {
                    code: -9,
                    angle_bits: 0,
                    extrapolating: 0,
                };
            }
            filter.apply(&mut frame);
            match model.estimate(&frame) {
                Ok(e) => CAnswer {
                    code: 0,
                    angle_bits: e.joint_angle_rad.to_bits(),
                    extrapolating: i32::from(e.extrapolating),
                },
                Err(estimator::EstimateError::NonFiniteOutput) => CAnswer {
                    code: -10,
                    angle_bits: 0,
                    extrapolating: 0,
                },
                Err(e) => panic!("the host estimator refused a finite row: {e}"),
            }
        })
        .collect()
}
