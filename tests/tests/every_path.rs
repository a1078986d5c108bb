//! One blob, one activation, the same bits on every path (issue #29): `tests/fixtures/every-path.blob` (the main
//! job's 6-15-1 bio-inspired network, trained behind a 1.5 ms input low-pass) on every sample of the four test
//! movements as `insideout evaluate` scores it, each movement one stream, through
//!
//! 1. the Rust host estimator (`Model::estimate` behind `InputFilterState`): the reference;
//! 2. the trainer's evaluation (`trainer::pipeline::evaluate_model`, what `insideout evaluate` runs);
//! 3. the estimator's C library (`estimator/ffi-staticlib`, built for the host, driven from C through
//!    `include/insideout.h`);
//! 4. the exported C estimator (`insideout export --format c`, compiled by the host's `cc` at -O2);
//!
//! with 0 differing bits allowed. The other two paths compare with these: the Python package against
//! `insideout evaluate --estimates` on the same blob and rows (`trainer/python/tests`,
//! `test_estimate_gives_the_bits_of_cli_evaluate_on_every_sample_of_the_test_movements`), the firmware under QEMU
//! against the host on the same blob and rows (`tests/hil.rs`,
//! `firmware_gives_the_host_bits_for_the_every_path_blob_on_the_test_movements`).

use std::path::PathBuf;

use estimator::SensorySet;
use insideout_cli::export::ExportedModel;
use insideout_tests::c_run::{self, CAnswer};
use insideout_tests::fixtures;

/// The target: at least this many rows through every path.
const MIN_ROWS: usize = 200_000;

fn tmp_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("every_path");
    std::fs::create_dir_all(&dir).expect("create the test directory");
    dir
}

/// Counts the rows where `got` differs from the host's answer (code; angle bits and flag when the host estimated)
/// and panics on the first, naming the path.
fn assert_same_bits(path: &str, movement: &str, host: &[CAnswer], got: &[CAnswer]) {
    assert_eq!(host.len(), got.len(), "{path}, {movement}: one answer per row");
    let differs = |h: &CAnswer, g: &CAnswer| {
        h.code != g.code
            || (h.code == 0 && (h.angle_bits != g.angle_bits || h.extrapolating != g.extrapolating))
    };
    let differing = host.iter().zip(got).filter(|(h, g)| differs(h, g)).count();
    if let Some(k) = host.iter().zip(got).position(|(h, g)| differs(h, g)) {
        panic!(
            "{path}, {movement}: {differing} of {} rows differ from the host estimator; the first, row {k}: host \
             {:?} ({} rad), {path} {:?} ({} rad)",
            host.len(),
            host[k],
            f32::from_bits(host[k].angle_bits),
            got[k],
            f32::from_bits(got[k].angle_bits)
        );
    }
}

#[test]
fn one_blob_gives_the_same_bits_on_the_host_in_evaluate_the_c_library_and_the_exported_c() {
    let blob = fixtures::every_path_blob();
    let model = &blob.model;
    assert!(
        model.input_filter.is_some(),
        "the blob exercises the input filter too"
    );
    let set = model.sensory_set;
    assert_eq!(set, SensorySet::BioInspired);
    let movements = fixtures::evaluated_movements(model);
    let streams: Vec<Vec<Vec<f32>>> = movements
        .iter()
        .map(|m| fixtures::movement_rows(m, set))
        .collect();
    let rows: usize = streams.iter().map(Vec::len).sum();
    assert!(rows >= MIN_ROWS, "{rows} rows");
    let host: Vec<Vec<CAnswer>> = streams.iter().map(|s| c_run::host_answers(model, s)).collect();
    assert!(
        host.iter().flatten().all(|a| a.code == 0),
        "the host estimates every row"
    );

    // The rows tell the activations apart: with libm's `tanhf` instead of the network's tanh (the Python package's
    // and `evaluate`'s before issue #29) many estimates would differ, so a path on another tanh fails below.
    let libm_differs: usize = streams
        .iter()
        .zip(&host)
        .map(|(stream, host)| {
            let mut filter = model.input_filter_state();
            stream
                .iter()
                .zip(host)
                .filter(|(row, h)| {
                    let mut frame = (*row).clone();
                    filter.apply(&mut frame);
                    let libm = model
                        .network
                        .estimate_with_tanh(&frame, estimator::math::tanh_libm);
                    libm.expect("estimates").joint_angle_rad.to_bits() != h.angle_bits
                })
                .count()
        })
        .sum();
    assert!(
        libm_differs > rows / 20,
        "only {libm_differs} rows tell libm's tanh from the network's"
    );

    // 2. The trainer's evaluation: the f32 estimates it scores, widened to f64 and back.
    let evaluations = trainer::pipeline::evaluate_model(model, None, &movements).expect("evaluates");
    for ((movement, evaluation), host) in evaluations.iter().zip(&host) {
        let got: Vec<CAnswer> = evaluation
            .estimate_rad
            .iter()
            .zip(host)
            .map(|(&y, h)| CAnswer {
                angle_bits: (y as f32).to_bits(),
                ..*h
            })
            .collect();
        assert_same_bits("evaluate", movement.name(), host, &got);
        let flagged = host.iter().filter(|a| a.extrapolating == 1).count();
        assert_eq!(
            evaluation.report.extrapolating_fraction,
            flagged as f64 / host.len() as f64,
            "evaluate, {}: the extrapolation flags",
            movement.name()
        );
    }

    // 3. The C library, from C.
    let dir = tmp_dir();
    let lib = c_run::build_ffi_staticlib();
    let blob_path = fixtures::every_path_blob_path();
    for ((m, stream), host) in movements.iter().zip(&streams).zip(&host) {
        let name = m.movement.name();
        let got = c_run::run_ffi(&dir, name, &lib, &blob_path, set.input_count(), stream);
        assert_same_bits("the C library", name, host, &got);
    }

    // 4. The exported C.
    let header = dir.join("every-path.h");
    let exported = ExportedModel::new(blob.bytes.clone(), model);
    std::fs::write(&header, exported.to_c_estimator("every-path.blob", "insideout"))
        .expect("write the header");
    for ((m, stream), host) in movements.iter().zip(&streams).zip(&host) {
        let name = m.movement.name();
        let got = c_run::run_exported(
            &dir,
            name,
            &header,
            "insideout",
            set.input_count(),
            stream,
            &["-O2"],
        );
        assert_same_bits("the exported C", name, host, &got);
    }
    // A network of these movements' plant: most rows within its babbled range, where the tanh is not saturated.
    let flagged = host.iter().flatten().filter(|a| a.extrapolating == 1).count();
    assert!(flagged < rows / 2, "{flagged} of {rows} rows extrapolate");
    println!(
        "every-path.blob: {rows} rows of the four test movements ({flagged} extrapolating), 0 differing bits between \
         the host estimator, evaluate, the C library and the exported C ({libm_differs} rows would differ with \
         libm's tanhf)"
    );
}
