//! `insideout export --format c`: the generated C99 estimator, compiled by the host's C compiler, against the Rust
//! estimator, bit for bit: every sample of the four simulated test movements, plus extrapolating rows, rows at the
//! extrapolation limit, saturating hidden units, overflowing and non-finite inputs; its input filter's refusals; and
//! the same C built with arm-none-eabi-gcc on four Cortex-M cores under QEMU. (`tests/every_path.rs` runs one blob
//! through this and every other path.)

use std::path::{Path, PathBuf};
use std::process::Command;

use estimator::{EstimateError, SensorySet};
use insideout_cli::export::ExportedModel;
use insideout_tests::c_run::{self, c_compiler, write_rows, CAnswer, C_FLAGS};
use insideout_tests::fixtures::{self, BlobFixture};

const SEED: u64 = 2021;

fn tmp_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("c_export");
    std::fs::create_dir_all(&dir).expect("create the test directory");
    dir
}

fn tmp(name: &str) -> PathBuf {
    tmp_dir().join(name)
}

/// Compiles the export driver against `header` with `extra` flags, runs it on `rows` and returns its answers.
fn run_c(
    name: &str,
    header: &Path,
    prefix: &str,
    inputs: usize,
    rows: &[Vec<f32>],
    extra: &[&str],
) -> Vec<CAnswer> {
    c_run::run_exported(&tmp_dir(), name, header, prefix, inputs, rows, extra)
}

/// Tallies of one comparison.
#[derive(Debug, Default)]
struct Counts {
    rows: usize,
    extrapolating: usize,
    non_finite_input: usize,
    non_finite_output: usize,
}

/// Asserts that the C answers are the Rust estimator's (behind the model's input filter, over the rows as one
/// stream), bit for bit, flag for flag, error for error.
fn assert_same(what: &str, blob: &BlobFixture, rows: &[Vec<f32>], c: &[CAnswer]) -> Counts {
    let mut counts = Counts::default();
    assert_eq!(rows.len(), c.len());
    let mut filter = blob.model.input_filter_state();
    for (k, (row, got)) in rows.iter().zip(c).enumerate() {
        let mut frame = row.clone();
        filter.apply(&mut frame);
        match blob.model.network.estimate(&frame) {
            Ok(want) => {
                assert_eq!(
                    got.code, 0,
                    "{what} row {k} {row:?}: C returned {got:?}, Rust {want:?}"
                );
                assert_eq!(
                    got.angle_bits,
                    want.joint_angle_rad.to_bits(),
                    "{what} row {k} {row:?}: C {} vs Rust {}",
                    f32::from_bits(got.angle_bits),
                    want.joint_angle_rad
                );
                assert_eq!(
                    got.extrapolating,
                    i32::from(want.extrapolating),
                    "{what} row {k} {row:?}: extrapolation flag"
                );
                counts.extrapolating += usize::from(want.extrapolating);
            }
            Err(EstimateError::NonFiniteInput { .. }) => {
                assert_eq!(got.code, -9, "{what} row {k} {row:?}: C returned {got:?}");
                counts.non_finite_input += 1;
            }
            Err(EstimateError::NonFiniteOutput) => {
                assert_eq!(got.code, -10, "{what} row {k} {row:?}: C returned {got:?}");
                counts.non_finite_output += 1;
            }
            Err(e) => panic!("{what} row {k}: unexpected Rust error {e}"),
        }
        counts.rows += 1;
    }
    counts
}

/// Rows beyond the movements: spread up to 1.5 range widths beyond either end (many extrapolating), at the
/// extrapolation limit (a few ulps either side), NaN and infinite inputs, and finite inputs so large that the
/// scaling overflows.
fn extra_rows(blob: &BlobFixture) -> Vec<Vec<f32>> {
    let net = &blob.model.network;
    let (min, max) = (net.input_min().to_vec(), net.input_max().to_vec());
    let r = min.len();
    let centre: Vec<f32> = (0..r).map(|i| 0.5 * (min[i] + max[i])).collect();
    let mut uniform = fixtures::uniform_stream(0x2545_f491);
    let mut rows = Vec::new();
    for k in 0..2000 {
        let spread = [1.0, 2.0, 4.0][k % 3];
        rows.push(
            (0..r)
                .map(|i| centre[i] + (uniform() - 0.5) * spread * (max[i] - min[i]))
                .collect(),
        );
    }
    // Each input at the flag's edge: (x − min)·gain − 1 = ±(1 + 2·margin), give or take a few ulps.
    let margin = net.extrapolation_margin();
    for i in 0..r {
        let width = max[i] - min[i];
        for edge in [min[i] - margin * width, max[i] + margin * width] {
            for ulps in -4_i32..=4 {
                let mut row = centre.clone();
                row[i] = f32::from_bits((edge.to_bits() as i32 + ulps) as u32);
                rows.push(row);
            }
        }
    }
    // Non-finite inputs, in every position.
    for i in 0..r {
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let mut row = centre.clone();
            row[i] = bad;
            rows.push(row);
        }
    }
    // Absurd but finite inputs: the scaled values overflow to ±infinity, the units then give ±1 or NaN.
    for pattern in 0..8_u32 {
        rows.push(
            (0..r)
                .map(|i| {
                    let sign = if (pattern >> (i % 3)) & 1 == 0 { 1.0 } else { -1.0 };
                    sign * [f32::MAX, 1e30, 3e38][(i + pattern as usize) % 3]
                })
                .collect(),
        );
    }
    let mut one_huge = centre.clone();
    one_huge[0] = f32::MAX;
    rows.push(one_huge);
    rows
}

/// The four simulated test movements' samples in `set`'s input order, as f32.
fn movement_rows(set: SensorySet) -> Vec<Vec<f32>> {
    let movements = trainer::pipeline::simulate_test_movements(
        &host_sim::PlantParams::default(),
        0,
        host_sim::SensorPreset::Ideal,
    )
    .expect("the test movements simulate");
    assert_eq!(movements.len(), 4);
    let mut rows = Vec::new();
    for m in &movements {
        let columns: Vec<&[f64]> = set.signals().iter().map(|&s| m.recording.signal(s)).collect();
        rows.extend(
            (0..m.recording.len()).map(|k| columns.iter().map(|c| c[k] as f32).collect::<Vec<f32>>()),
        );
    }
    rows
}

/// Exports `blob` as a C estimator with `prefix`, compiles it and compares it with Rust on `rows`, at -O2 (the
/// documented build) and -O0 / -O3. Returns the counts of the -O2 run.
fn check(name: &str, blob: &BlobFixture, prefix: &str, rows: &[Vec<f32>]) -> Counts {
    let exported = ExportedModel::new(blob.bytes.clone(), &blob.model);
    let header = tmp(&format!("{name}.h"));
    std::fs::write(&header, exported.to_c_estimator(name, prefix)).expect("write the header");
    let inputs = blob.model.network.inputs();
    let mut counts = None;
    for opt in ["-O2", "-O0", "-O3"] {
        let c = run_c(name, &header, &prefix.to_ascii_lowercase(), inputs, rows, &[opt]);
        let got = assert_same(&format!("{name} {opt}"), blob, rows, &c);
        counts.get_or_insert(got);
    }
    let counts = counts.expect("one run");
    println!(
        "{name}: {} rows compared bit for bit ({} extrapolating, {} non-finite input, {} non-finite output)",
        counts.rows, counts.extrapolating, counts.non_finite_input, counts.non_finite_output
    );
    counts
}

/// Informational: the same header built with FMA contraction (`-ffp-contract=fast -mfma`, what GCC's GNU modes do
/// on an FMA target) differs from Rust: the comparison sees the flag that keeps the bits.
fn fma_sensitivity(blob: &BlobFixture, rows: &[Vec<f32>]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("fma") {
        let header = tmp("bio-trained.h");
        let inputs = blob.model.network.inputs();
        let c = run_c(
            "fma",
            &header,
            "insideout",
            inputs,
            rows,
            &["-O2", "-mfma", "-ffp-contract=fast"],
        );
        let differ = rows
            .iter()
            .zip(&c)
            .filter(|(row, got)| {
                blob.model
                    .network
                    .estimate(row)
                    .is_ok_and(|want| want.joint_angle_rad.to_bits() != got.angle_bits)
            })
            .count();
        println!(
            "note: built with -ffp-contract=fast -mfma instead, {differ} of {} estimates differ from Rust",
            rows.len()
        );
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (blob, rows);
}

#[test]
fn c_estimator_matches_the_rust_estimator_bit_for_bit() {
    // A really (if briefly) trained bio-inspired 6-15-1 network, on the four test movements and the extra rows.
    let (trained, _) =
        fixtures::trained_blob(SensorySet::BioInspired, 15, 3.0, 100, SEED).expect("the network trains");
    let mut rows = movement_rows(SensorySet::BioInspired);
    let movement_samples = rows.len();
    assert!(movement_samples > 1000, "{movement_samples} movement samples");
    rows.extend(extra_rows(&trained));
    let counts = check("bio-trained", &trained, "insideout", &rows);
    fma_sensitivity(&trained, &rows);
    assert_eq!(counts.rows, rows.len());
    assert!(counts.extrapolating > 500, "{counts:?}");
    assert_eq!(counts.non_finite_input, 18, "{counts:?}");
    println!("of which {movement_samples} are the samples of the four test movements");

    // The same network behind a 1.5 ms input low-pass (a version-2 blob): the C filter is the Rust one, bit for
    // bit, over the movements' samples as one stream, and it changes the estimates.
    let mut model = trained.model.clone();
    model.input_filter = Some(estimator::InputLowPass::new(1.5e-3, 1e-3).unwrap());
    let mut bytes = vec![0u8; estimator::max_encoded_len(6, 15)];
    let n = model.encode(&mut bytes).expect("encodes");
    bytes.truncate(n);
    let filtered = BlobFixture::from_bytes(bytes).expect("a valid version-2 blob");
    let movement_only = &rows[..movement_samples];
    check("bio-lowpass", &filtered, "lp", movement_only);
    let unfiltered_differ = movement_only
        .iter()
        .scan(filtered.model.input_filter_state(), |state, row| {
            let mut frame = row.clone();
            state.apply(&mut frame);
            Some(frame != *row)
        })
        .filter(|&differs| differs)
        .count();
    assert!(
        unfiltered_differ > movement_samples / 2,
        "{unfiltered_differ} filtered rows differ"
    );

    // Saturating units (weights 20× the usual draw: many |a| > 9, the tanh's ±1 branch) and other input counts
    // (12, 4: the other sensory sets), with other prefixes.
    let babbling = fixtures::babbling(3.0, SEED);
    for (name, set, hidden, scale, prefix) in [
        ("bio-saturating", SensorySet::BioInspired, 15, 20.0, "sat"),
        ("all-seeded", SensorySet::AllAvailable, 7, 1.0, "io_all"),
        ("motor-pos-vel-seeded", SensorySet::MotorPosVel, 3, 3.0, "Kin"),
    ] {
        let bytes = fixtures::scaled_seeded_blob(set, hidden, &babbling, SEED + 7, scale);
        let blob = BlobFixture::from_bytes(bytes).expect("a valid blob");
        let mut rows = movement_rows(set);
        rows.extend(extra_rows(&blob));
        let counts = check(name, &blob, prefix, &rows);
        assert!(
            counts.extrapolating > 0 && counts.non_finite_input > 0,
            "{counts:?}"
        );
    }
}

/// The header alone (nothing called) and a Cortex-M-style use compile without a warning, and the generated
/// header refuses `-ffast-math`.
#[test]
fn c_estimator_header_compiles_cleanly_and_refuses_fast_math() {
    let babbling = fixtures::babbling(1.0, SEED);
    let bytes = fixtures::seeded_blob(SensorySet::BioInspired, 15, &babbling, SEED);
    let blob = BlobFixture::from_bytes(bytes).expect("a valid blob");
    let header = tmp("plain.h");
    let text = ExportedModel::new(blob.bytes.clone(), &blob.model).to_c_estimator("plain", "insideout");
    assert!(text.contains("static inline int insideout_estimate(const float inputs[INSIDEOUT_INPUTS]"));
    assert!(text.contains("#include <stdint.h>") && !text.contains("<math.h>"));
    std::fs::write(&header, text).expect("write the header");
    let cc = c_compiler();
    let compile = |source: &str, flags: &[&str]| {
        let file = tmp("plain-use.c");
        std::fs::write(&file, source).expect("write the source");
        Command::new(&cc)
            .args(C_FLAGS)
            .args(["-O2", "-Wconversion", "-Wmissing-prototypes", "-c", "-o"])
            .arg(tmp("plain-use.o"))
            .args(flags)
            .arg(&file)
            .output()
            .expect("run the C compiler")
    };
    let include = format!("#include \"{}\"\n", header.display());
    let used = format!(
        "{include}int probe(const float x[INSIDEOUT_INPUTS], float *y, int *e);\n\
         int probe(const float x[INSIDEOUT_INPUTS], float *y, int *e) {{ return insideout_estimate(x, y, e); }}\n"
    );
    for source in [include.as_str(), used.as_str()] {
        let o = compile(source, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let o = compile(&used, &["-ffast-math"]);
    assert!(!o.status.success(), "-ffast-math is refused");
    assert!(String::from_utf8_lossy(&o.stderr).contains("-ffast-math changes the results"));
}

/// The C side of the filter checks: writes the codes of `filter(NULL, x)`, `filter(&filter, NULL)`,
/// `estimate(NULL, &angle, &e)` and `estimate(x, NULL, &e)` (each on a filter and an `x` it must leave alone, and
/// then 1 if both are unchanged), then per row of the stream (as [`write_rows`] writes it): the filter's code, 1 if
/// it left `x` unchanged, 1 if it left the filter state unchanged, the `x` it handed on (bits), the estimate's code,
/// the angle's bits and the flag. All as little-endian i32.
const FILTER_DRIVER: &str = r#"#include <stdio.h>
#include <stdint.h>
#include <string.h>
#include PREFIXED_HEADER

static int put(FILE *out, int32_t v) { return fwrite(&v, sizeof v, 1, out) == 1; }

int main(int argc, char **argv)
{
    FILE *in, *out;
    uint32_t header[2], row;
    PREFIX_FILTER_T filter, before;
    float x[PREFIX_INPUTS], x_before[PREFIX_INPUTS];
    float angle = 0.0f;
    int extrapolating = -1, i, ok = 1;
    if (argc != 3) return 2;
    in = fopen(argv[1], "rb");
    out = fopen(argv[2], "wb");
    if (!in || !out) return 3;
    if (fread(header, sizeof header, 1, in) != 1 || header[1] != PREFIX_INPUTS) return 4;
    /* The null pointers, on a started filter and a finite x that must come through untouched. */
    memset(&filter, 0, sizeof filter);
    for (i = 0; i < PREFIX_INPUTS; i++) x[i] = 0.25f * (float)i;
    (void)PREFIX_FILTER(&filter, x);
    memcpy(&before, &filter, sizeof filter);
    memcpy(x_before, x, sizeof x);
    ok &= put(out, (int32_t)PREFIX_FILTER(NULL, x));
    ok &= put(out, (int32_t)PREFIX_FILTER(&filter, NULL));
    ok &= put(out, (int32_t)PREFIX_ESTIMATE(NULL, &angle, &extrapolating));
    ok &= put(out, (int32_t)PREFIX_ESTIMATE(x, NULL, &extrapolating));
    ok &= put(out, memcmp(&before, &filter, sizeof filter) == 0 && memcmp(x_before, x, sizeof x) == 0
                       && angle == 0.0f && extrapolating == -1);
    /* The stream, on a new filter. */
    memset(&filter, 0, sizeof filter);
    for (row = 0; row < header[0]; row++) {
        int code;
        uint32_t bits;
        if (fread(x, sizeof x, 1, in) != 1) return 5;
        memcpy(&before, &filter, sizeof filter);
        memcpy(x_before, x, sizeof x);
        code = PREFIX_FILTER(&filter, x);
        ok &= put(out, (int32_t)code);
        ok &= put(out, memcmp(x_before, x, sizeof x) == 0);
        ok &= put(out, memcmp(&before, &filter, sizeof filter) == 0);
        for (i = 0; i < PREFIX_INPUTS; i++) {
            memcpy(&bits, &x[i], sizeof bits);
            ok &= put(out, (int32_t)bits);
        }
        angle = 0.0f;
        extrapolating = -1;
        ok &= put(out, (int32_t)PREFIX_ESTIMATE(x, &angle, &extrapolating));
        memcpy(&bits, &angle, sizeof bits);
        ok &= put(out, (int32_t)bits);
        ok &= put(out, (int32_t)extrapolating);
    }
    return ok && fclose(out) == 0 ? 0 : 7;
}
"#;

/// One row's answer from [`FILTER_DRIVER`].
#[derive(Debug, Clone, PartialEq)]
struct FilterRow {
    filter_code: i32,
    x_unchanged: bool,
    state_unchanged: bool,
    filtered_bits: Vec<u32>,
    estimate: CAnswer,
}

/// Compiles [`FILTER_DRIVER`] against `header` (-O2 and the documented flags) and runs it on `rows`: the four
/// null-pointer codes, whether those calls left everything alone, and one [`FilterRow`] per row.
fn run_filter_driver(
    name: &str,
    header: &Path,
    prefix: &str,
    inputs: usize,
    rows: &[Vec<f32>],
) -> ([i32; 4], bool, Vec<FilterRow>) {
    let driver = tmp(&format!("{name}-filter-driver.c"));
    std::fs::write(&driver, FILTER_DRIVER).expect("write the driver");
    let exe = tmp(&format!("{name}-filter"));
    let upper = prefix.to_ascii_uppercase();
    let flags = [
        "-O2".to_string(),
        format!("-DPREFIXED_HEADER=\"{}\"", header.display()),
        format!("-DPREFIX_INPUTS={upper}_INPUTS"),
        format!("-DPREFIX_ESTIMATE={prefix}_estimate"),
        format!("-DPREFIX_FILTER_T={prefix}_input_filter_t"),
        format!("-DPREFIX_FILTER={prefix}_filter_inputs"),
    ];
    c_run::compile(&driver, &exe, &flags, &[]);
    let (input, answers) = (
        tmp(&format!("{name}-filter.rows")),
        tmp(&format!("{name}-filter.out")),
    );
    write_rows(&input, inputs, rows);
    let status = Command::new(&exe)
        .arg(&input)
        .arg(&answers)
        .status()
        .expect("run the C driver");
    assert!(
        status.success(),
        "the C filter driver failed (a null pointer dereferenced?): {status}"
    );
    let bytes = std::fs::read(&answers).expect("read the C answers");
    let words: Vec<i32> = bytes
        .chunks_exact(4)
        .map(|w| i32::from_le_bytes([w[0], w[1], w[2], w[3]]))
        .collect();
    let per_row = 6 + inputs;
    assert_eq!(words.len(), 5 + rows.len() * per_row, "one answer per row");
    let null_codes = [words[0], words[1], words[2], words[3]];
    let answers = words[5..]
        .chunks_exact(per_row)
        .map(|r| FilterRow {
            filter_code: r[0],
            x_unchanged: r[1] == 1,
            state_unchanged: r[2] == 1,
            filtered_bits: r[3..3 + inputs].iter().map(|&b| b as u32).collect(),
            estimate: CAnswer {
                code: r[3 + inputs],
                angle_bits: r[4 + inputs] as u32,
                extrapolating: r[5 + inputs],
            },
        })
        .collect();
    (null_codes, words[4] == 1, answers)
}

/// `<prefix>_filter_inputs` checks its pointers (the Rust FFI's −1 for NULL, and not a dereference) and its
/// sample before filtering it, as the firmware does: a NaN or infinite sample is refused with −9 and leaves the
/// input and the filter state alone, so the stream goes on as though it had never come. With a low-pass (a
/// version-2 blob) and without one: every finite row of a stream with refused samples in between (the first
/// sample among them) gives exactly, bit for bit, the answers of the same stream without them, its filtered inputs
/// are the Rust `InputFilterState`'s over the finite samples, and its estimates the Rust estimator's.
#[test]
fn c_filter_refuses_null_pointers_and_non_finite_samples_without_poisoning_its_state() {
    let babbling = fixtures::babbling(1.0, SEED);
    let plain = BlobFixture::from_bytes(fixtures::seeded_blob(
        SensorySet::BioInspired,
        15,
        &babbling,
        SEED,
    ))
    .expect("a valid blob");
    let lowpass = fixtures::with_input_lowpass(&plain, 1.5e-3);
    let net = &plain.model.network;
    let (min, max) = (net.input_min().to_vec(), net.input_max().to_vec());
    let r = min.len();
    let mut uniform = fixtures::uniform_stream(0x9e37_79b9);
    let clean: Vec<Vec<f32>> = (0..400)
        .map(|_| (0..r).map(|i| min[i] + uniform() * (max[i] - min[i])).collect())
        .collect();
    // The same stream with refused samples: one first of all, then NaN / ±infinity in each position, one or two
    // in a row. `finite_at[k]` is the clean row that row k of the stream is, if any.
    let (mut stream, mut finite_at) = (Vec::new(), Vec::new());
    for (k, row) in clean.iter().enumerate() {
        if k % 37 == 0 {
            let bad = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY][(k / 37) % 3];
            for repeat in 0..1 + (k / 37) % 2 {
                let mut refused = row.clone();
                refused[(k / 37 + repeat) % r] = bad;
                stream.push(refused);
                finite_at.push(None);
            }
        }
        stream.push(row.clone());
        finite_at.push(Some(k));
    }
    let refused = finite_at.iter().filter(|k| k.is_none()).count();
    assert!(
        refused > 12 && finite_at[0].is_none(),
        "{refused} refused samples"
    );

    for (name, blob, prefix) in [
        ("filter-plain", &plain, "plain"),
        ("filter-lowpass", &lowpass, "lp"),
    ] {
        assert_eq!(blob.model.input_filter.is_some(), prefix == "lp");
        let header = tmp(&format!("{name}.h"));
        let text = ExportedModel::new(blob.bytes.clone(), &blob.model).to_c_estimator(name, prefix);
        std::fs::write(&header, text).expect("write the header");
        let (nulls, untouched, with_refused) = run_filter_driver(name, &header, prefix, r, &stream);
        assert_eq!(nulls, [-1; 4], "{name}: the codes of filter(NULL, x), filter(f, NULL), estimate(NULL, ..), estimate(x, NULL, ..)");
        assert!(
            untouched,
            "{name}: a call refused for a null pointer wrote something"
        );
        let (_, _, without) = run_filter_driver(&format!("{name}-clean"), &header, prefix, r, &clean);

        let mut rust_filter = blob.model.input_filter_state();
        for (k, (got, at)) in with_refused.iter().zip(&finite_at).enumerate() {
            let Some(at) = *at else {
                assert_eq!(got.filter_code, -9, "{name} row {k} {:?}: {got:?}", stream[k]);
                assert!(
                    got.x_unchanged && got.state_unchanged,
                    "{name} row {k}: a refused sample wrote: {got:?}"
                );
                assert_eq!(got.estimate.code, -9, "{name} row {k}: {got:?}");
                continue;
            };
            assert_eq!(
                *got, without[at],
                "{name} row {k}: after the refused samples, not the answer of the stream without them"
            );
            assert_eq!(got.filter_code, 0, "{name} row {k}: {got:?}");
            let mut frame = clean[at].clone();
            rust_filter.apply(&mut frame);
            let want: Vec<u32> = frame.iter().map(|v| v.to_bits()).collect();
            assert_eq!(
                got.filtered_bits, want,
                "{name} row {k}: the C filter is not the Rust one"
            );
            let e = blob
                .model
                .network
                .estimate(&frame)
                .expect("an in-range row estimates");
            assert_eq!(
                (
                    got.estimate.code,
                    got.estimate.angle_bits,
                    got.estimate.extrapolating
                ),
                (0, e.joint_angle_rad.to_bits(), i32::from(e.extrapolating)),
                "{name} row {k}: C vs the Rust estimator"
            );
        }
        println!(
            "{name}: {} rows, {refused} refused (-9, nothing written); the finite ones bit for bit the stream \
             without them and the Rust estimator",
            stream.len()
        );
    }
}

/// The bare-metal Cortex-M4F program around the C estimator: a vector table, semihosting output, the estimate of
/// every row of `probe_rows` (printed as `R code bits extrapolating`, hex), then per timed row `T calibration empty
/// estimate`: SysTick ticks of 200 000 known instructions, and of `PROBE_REPS` calls through a function pointer to
/// an empty function and to the estimator (QEMU `-icount`: ticks are proportional to instructions).
const M4_PROBE: &str = r#"#include <stdint.h>
#include PROBE_HEADER
#include PROBE_ROWS

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define CPACR (*(volatile uint32_t *)0xE000ED88u)

typedef int (*estimate_fn)(const float *, float *, int *);
extern uint32_t __stack_top;
void reset_handler(void);
void fault_handler(void);
int main(void);

__attribute__((section(".vectors"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))&__stack_top, reset_handler, fault_handler, fault_handler, fault_handler, fault_handler,
    fault_handler, 0, 0, 0, 0, fault_handler, fault_handler, 0, fault_handler, fault_handler,
};

static int semihost(int op, const void *arg)
{
    register int r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static void put(const char *s) { (void)semihost(0x04, s); }

static void exit_with(uint32_t code)
{
    uint32_t block[2] = {0x20026u, code};
    (void)semihost(0x20, block);
    for (;;) {
    }
}

void fault_handler(void) { put("FAULT\n"); exit_with(3); }

static void put_hex(uint32_t v)
{
    char b[10];
    int i;
    for (i = 0; i < 8; i++) {
        uint32_t d = (v >> (28 - 4 * i)) & 0xFu;
        b[i] = (char)(d < 10u ? '0' + (int)d : 'a' + (int)d - 10);
    }
    b[8] = ' ';
    b[9] = 0;
    put(b);
}

static uint32_t ticks_since(uint32_t start) { return (start - SYST_CVR) & 0xFFFFFFu; }

static void spin(uint32_t n) { __asm__ volatile(".syntax unified\n1: subs %0, %0, #1\n bne 1b" : "+l"(n) : : "cc"); }

__attribute__((noinline)) static int empty_estimate(const float *x, float *y, int *e)
{
    __asm__ volatile("" : : "r"(x), "r"(y), "r"(e) : "memory");
    return 0;
}

static int estimate(const float *x, float *y, int *e) { return PROBE_ESTIMATE(x, y, e); }

__attribute__((noinline)) static uint32_t time_calls(estimate_fn volatile *fn, const float *x)
{
    float y = 0.0f;
    int e = 0;
    uint32_t k, start = SYST_CVR;
    for (k = 0; k < PROBE_REPS; k++) {
        (void)(*fn)(x, &y, &e);
    }
    return ticks_since(start);
}

int main(void)
{
    static estimate_fn volatile fn;
    uint32_t row, start, calibration;
    SYST_RVR = 0xFFFFFFu;
    SYST_CVR = 0u;
    SYST_CSR = 5u;
    for (row = 0; row < PROBE_ROW_COUNT; row++) {
        float y = 0.0f;
        int e = -1;
        int code = PROBE_ESTIMATE(probe_rows[row], &y, &e);
        uint32_t bits;
        __builtin_memcpy(&bits, &y, sizeof bits);
        put("R ");
        put_hex((uint32_t)code);
        put_hex(bits);
        put_hex((uint32_t)e);
        put("\n");
    }
    for (row = 0; row < PROBE_TIMED_ROWS; row++) {
        start = SYST_CVR;
        spin(100000u);
        calibration = ticks_since(start);
        put("T ");
        put_hex(calibration);
        fn = empty_estimate;
        put_hex(time_calls(&fn, probe_rows[row]));
        fn = estimate;
        put_hex(time_calls(&fn, probe_rows[row]));
        put("\n");
    }
    exit_with(0);
    return 0;
}

void reset_handler(void)
{
#ifdef __ARM_FP
    CPACR |= 0xFu << 20;
    __asm__ volatile("dsb\n isb" : : : "memory");
#endif
    exit_with((uint32_t)main());
}
"#;

/// The probe's linker script for code at `flash` and RAM at `ram` (64 KiB, or the core's QEMU board's).
fn link_script(flash: u32, ram: u32, ram_len_kib: u32) -> String {
    format!(
        "MEMORY {{ FLASH (rx) : ORIGIN = {flash:#x}, LENGTH = 256K\n RAM (rwx) : ORIGIN = {ram:#x}, LENGTH = \
         {ram_len_kib}K }}\nENTRY(reset_handler)\nSECTIONS {{\n .vectors : {{ KEEP(*(.vectors)) }} > FLASH\n \
         .text : {{ *(.text*) *(.rodata*) }} > FLASH\n .data : {{ *(.data*) }} > RAM AT > FLASH\n .bss (NOLOAD) : \
         {{ *(.bss*) *(COMMON) }} > RAM\n __stack_top = ORIGIN(RAM) + LENGTH(RAM);\n}}\n"
    )
}

/// The generated header's documented flags and no C library, for every core.
const COMMON_FLAGS: &[&str] = &[
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-O2",
    "-mthumb",
    "-ffp-contract=off",
    "-ffreestanding",
    "-nostdlib",
    "-nostartfiles",
];

/// A core the C estimator is run on: its compiler flags, its QEMU machine, the probe's memory.
struct CCore {
    name: &'static str,
    flags: &'static [&'static str],
    machine: &'static [&'static str],
    flash: u32,
    ram: u32,
    ram_len_kib: u32,
}

const C_CORES: [CCore; 4] = [
    CCore {
        name: "Cortex-M4F",
        flags: &["-mcpu=cortex-m4", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"],
        machine: &["-machine", "mps2-an386", "-cpu", "cortex-m4"],
        flash: 0x0,
        ram: 0x2000_0000,
        ram_len_kib: 64,
    },
    CCore {
        name: "Cortex-M0 (soft-float)",
        flags: &["-mcpu=cortex-m0", "-mfloat-abi=soft"],
        machine: &["-machine", "microbit"],
        flash: 0x0,
        ram: 0x2000_0000,
        ram_len_kib: 16,
    },
    CCore {
        name: "Cortex-M33",
        flags: &["-mcpu=cortex-m33", "-mfloat-abi=hard", "-mfpu=fpv5-sp-d16"],
        machine: &["-machine", "mps2-an505"],
        flash: 0x1000_0000,
        ram: 0x3800_0000,
        ram_len_kib: 64,
    },
    CCore {
        name: "Cortex-M7",
        flags: &["-mcpu=cortex-m7", "-mfloat-abi=hard", "-mfpu=fpv5-sp-d16"],
        machine: &["-machine", "mps2-an500", "-cpu", "cortex-m7"],
        flash: 0x0,
        ram: 0x2000_0000,
        ram_len_kib: 64,
    },
];

fn tool_runs(tool: &str) -> bool {
    Command::new(tool)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// The C estimator compiled by arm-none-eabi-gcc and run under QEMU (`-icount`) on a Cortex-M4F (`mps2-an386`), a
/// Cortex-M0 in soft-float (`microbit`), a Cortex-M33 (`mps2-an505`) and a Cortex-M7 (`mps2-an500`): its estimates
/// are the Rust estimator's bit for bit on each (single-precision FPUs, no FMA; or the soft-float
/// routines), and it prints the instructions per estimate.
#[test]
fn c_estimator_on_four_cortex_m_cores_under_qemu_matches_rust_and_counts_its_instructions() {
    for tool in ["arm-none-eabi-gcc", "qemu-system-arm"] {
        assert!(
            tool_runs(tool),
            "`{tool}` is missing: ./ci.sh installs it (Debian: gcc-arm-none-eabi, qemu-system-arm)"
        );
    }
    let (trained, _) =
        fixtures::trained_blob(SensorySet::BioInspired, 15, 3.0, 100, SEED).expect("the network trains");
    let inputs = trained.model.network.inputs();
    let mut rows: Vec<Vec<f32>> = movement_rows(SensorySet::BioInspired)
        .into_iter()
        .step_by(400)
        .collect();
    rows.extend(extra_rows(&trained).into_iter().step_by(5));
    let header = tmp("m4.h");
    std::fs::write(
        &header,
        ExportedModel::new(trained.bytes.clone(), &trained.model).to_c_estimator("m4", "insideout"),
    )
    .expect("write the header");
    let mut table = format!(
        "#define PROBE_ROW_COUNT {}u\nstatic const float probe_rows[{}][{inputs}] = {{\n",
        rows.len(),
        rows.len()
    );
    for row in &rows {
        let cells: Vec<String> = row
            .iter()
            .map(|v| format!("__builtin_bit_cast_f32(0x{:08x}u)", v.to_bits()))
            .collect();
        table.push_str(&format!("    {{{}}},\n", cells.join(", ")));
    }
    table.push_str("};\n");
    // C99 has no bit cast in a constant initialiser: spell each value as a hex float (exact; NaN/inf as macros).
    let table = table.replace("__builtin_bit_cast_f32", "PROBE_F32");
    let rows_header = tmp("m4-rows.h");
    let mut defs = String::from("#define PROBE_F32(bits) PROBE_F32_##bits\n");
    let literal = |bits: u32| -> String {
        let v = f32::from_bits(bits);
        if v.is_nan() {
            "(__builtin_nanf(\"\"))".to_string()
        } else if v.is_infinite() {
            if v > 0.0 {
                "(__builtin_inff())".to_string()
            } else {
                "(-__builtin_inff())".to_string()
            }
        } else {
            format!("{}f", hex_float(v))
        }
    };
    let mut seen = std::collections::BTreeSet::new();
    for row in &rows {
        for v in row {
            if seen.insert(v.to_bits()) {
                defs.push_str(&format!(
                    "#define PROBE_F32_0x{:08x}u {}\n",
                    v.to_bits(),
                    literal(v.to_bits())
                ));
            }
        }
    }
    std::fs::write(&rows_header, format!("{defs}{table}")).expect("write the rows");
    let source = tmp("m4-probe.c");
    std::fs::write(&source, M4_PROBE).expect("write the probe");
    for (k, core) in C_CORES.iter().enumerate() {
        run_on_core(core, k, &source, &header, &rows_header, &trained, &rows);
    }
}

/// Builds the probe for `core`, runs it under QEMU, checks its answers against the Rust estimator and prints its
/// instructions per estimate.
fn run_on_core(
    core: &CCore,
    index: usize,
    source: &Path,
    header: &Path,
    rows_header: &Path,
    trained: &BlobFixture,
    rows: &[Vec<f32>],
) {
    let (link, elf) = (
        tmp(&format!("probe-{index}.ld")),
        tmp(&format!("probe-{index}.elf")),
    );
    std::fs::write(&link, link_script(core.flash, core.ram, core.ram_len_kib))
        .expect("write the linker script");
    const TIMED_ROWS: usize = 20;
    // Soft-float: about 100 times the instructions; fewer repetitions keep SysTick's 24 bits enough.
    let reps: u32 = if core.flags.contains(&"-mfloat-abi=soft") {
        10
    } else {
        200
    };
    let output = Command::new("arm-none-eabi-gcc")
        .args(COMMON_FLAGS)
        .args(core.flags)
        .arg(format!("-DPROBE_HEADER=\"{}\"", header.display()))
        .arg(format!("-DPROBE_ROWS=\"{}\"", rows_header.display()))
        .arg("-DPROBE_ESTIMATE=insideout_estimate")
        .arg(format!("-DPROBE_TIMED_ROWS={TIMED_ROWS}u"))
        .arg(format!("-DPROBE_REPS={reps}u"))
        .arg("-T")
        .arg(&link)
        .arg(source)
        .arg("-o")
        .arg(&elf)
        .arg("-lgcc")
        .output()
        .expect("run arm-none-eabi-gcc");
    assert!(
        output.status.success(),
        "arm-none-eabi-gcc failed for the {}:\n{}",
        core.name,
        String::from_utf8_lossy(&output.stderr)
    );
    let run = Command::new("timeout")
        .args(["120", "qemu-system-arm"])
        .args(core.machine)
        .args(["-display", "none"])
        .args(["-monitor", "none", "-serial", "null", "-icount", "shift=3"])
        .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
        .arg(&elf)
        .output()
        .expect("run qemu-system-arm");
    // QEMU writes the semihosting console to stderr (and nothing else here).
    let stdout = format!(
        "{}{}",
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(
        run.status.success(),
        "the probe failed under QEMU on the {} ({}): {}",
        core.name,
        run.status,
        stdout.lines().last().unwrap_or("")
    );
    let hex = |w: &str| u32::from_str_radix(w, 16).expect("a hex word");
    let mut answers = Vec::new();
    let mut per_estimate = Vec::new();
    for line in stdout.lines() {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["R", code, bits, e] => answers.push(CAnswer {
                code: hex(code) as i32,
                angle_bits: hex(bits),
                extrapolating: hex(e) as i32,
            }),
            ["T", calibration, empty, estimate] => {
                let instructions_per_tick = 200_000.0 / f64::from(hex(calibration));
                let ticks = f64::from(hex(estimate)) - f64::from(hex(empty));
                per_estimate.push(ticks * instructions_per_tick / f64::from(reps));
            }
            _ => panic!("unexpected probe output line {line:?}"),
        }
    }
    assert_eq!(answers.len(), rows.len(), "one answer per row");
    let counts = assert_same(&format!("{} C", core.name), trained, rows, &answers);
    assert!(
        counts.extrapolating > 0 && counts.non_finite_input > 0,
        "{counts:?}"
    );
    assert_eq!(per_estimate.len(), TIMED_ROWS);
    let (min, max) = per_estimate
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    let mean = per_estimate.iter().sum::<f64>() / per_estimate.len() as f64;
    assert!(min > 100.0, "a 6-15-1 estimate cannot take {min:.0} instructions");
    println!(
        "C estimator on the {} (QEMU -icount, arm-none-eabi-gcc -O2): {} rows bit for bit; instructions per \
         6-15-1 estimate (beyond an empty call) over {TIMED_ROWS} movement rows: {min:.0}–{max:.0}, mean {mean:.0}",
        core.name, counts.rows
    );
}

/// `v` as a C99 hexadecimal floating constant (exact).
fn hex_float(v: f32) -> String {
    if v == 0.0 {
        return if v.is_sign_negative() {
            "-0x0p+0".into()
        } else {
            "0x0p+0".into()
        };
    }
    let bits = v.to_bits();
    let sign = if bits >> 31 == 1 { "-" } else { "" };
    let exponent = ((bits >> 23) & 0xff) as i32;
    let mantissa = bits & 0x7f_ffff;
    if exponent == 0 {
        // Subnormal: 0x0.mantissa × 2^-126 (23 mantissa bits, shifted to 24 for whole hex digits).
        format!("{sign}0x0.{:06x}p-126", mantissa << 1)
    } else {
        format!("{sign}0x1.{:06x}p{:+}", mantissa << 1, exponent - 127)
    }
}
