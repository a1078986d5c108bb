//! Measures the firmware under QEMU: Cortex-M4 instructions per estimate (`-icount` + SysTick, calibrated), the
//! estimate path's stack depth, the peak stack since boot, and frames per second through the HIL link.
//!
//! ```sh
//! cargo fw-build && cargo run --release -p insideout-tests --example hil_measure
//! INSIDEOUT_FIRMWARE_ELF=path/to/other.elf cargo run --release -p insideout-tests --example hil_measure
//! ```
//! The model is the HIL tests' 6-15-1 bio-inspired fixture (the paper's default size, briefly trained).

use std::time::{Duration, Instant};

use estimator::SensorySet;
use firmware_example::{Reply, Request};
use insideout_tests::fixtures;
use insideout_tests::{Firmware, HarnessError, QemuOptions, QemuSession};

/// QEMU `-icount shift=3`: 8 ns of virtual time per instruction, 5 instructions per 25 MHz SysTick tick.
const ICOUNT_SHIFT: u8 = 3;
const REPETITIONS: u16 = 1000;
const STREAM_FRAMES: usize = 2_000;

fn main() -> Result<(), HarnessError> {
    let firmware = Firmware::locate()?;
    println!("firmware: {}", firmware.elf.display());
    let seed = 2021;
    let (blob, _) = fixtures::trained_blob(SensorySet::BioInspired, 15, 3.0, 100, seed).expect("training");
    let blob_path = blob.write_to(&std::env::temp_dir().join("insideout-hil-measure.blob"))?;
    let windows = fixtures::movement_windows(500, seed);

    let mut options = QemuOptions::new(&firmware);
    options.blob = Some(blob_path.clone());
    options.timeout = Duration::from_secs(120);
    options.icount_shift = Some(ICOUNT_SHIFT);
    let mut qemu = QemuSession::start_with(&options)?;
    println!("boot status: {:?}", qemu.boot_status());
    let mut per_estimate = Vec::new();
    let (mut stack, mut peak) = (0, 0);
    for window in &windows {
        let rows = window.sensor_rows(SensorySet::BioInspired);
        for row in rows.iter().step_by(100) {
            let sensors = heapless::Vec::from_slice(row).expect("6 values");
            match qemu.request(&Request::Profile {
                seq: 0,
                sensors,
                repetitions: REPETITIONS,
            })? {
                Reply::Profile(report) => {
                    per_estimate.push(report.instructions_per_estimate());
                    stack = stack.max(report.estimate_stack_bytes);
                    peak = peak.max(report.peak_stack_bytes);
                    if per_estimate.len() == 1 {
                        println!("first profile: {report:?}");
                    }
                }
                other => panic!("unexpected reply {other:?}"),
            }
        }
    }
    qemu.stop();
    let n = per_estimate.len() as f64;
    let mean = per_estimate.iter().sum::<f64>() / n;
    let min = per_estimate.iter().copied().fold(f64::INFINITY, f64::min);
    let max = per_estimate.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    println!(
        "instructions per 6-15-1 estimate over {} inputs ({REPETITIONS} repetitions each): mean {mean:.1}, \
         min {min:.1}, max {max:.1}",
        per_estimate.len()
    );
    println!("stack: estimate path {stack} bytes, peak since boot {peak} bytes");

    // Throughput: no icount (QEMU runs as fast as it can), 8 frames in flight.
    let mut qemu = QemuSession::start(&firmware, Some(&blob_path), Duration::from_secs(120))?;
    let rows: Vec<Vec<f32>> = windows
        .iter()
        .flat_map(|w| w.sensor_rows(SensorySet::BioInspired))
        .cycle()
        .take(STREAM_FRAMES)
        .collect();
    for window in [1usize, 8] {
        let start = Instant::now();
        let replies = qemu.estimate_stream(0, &rows, window)?;
        let seconds = start.elapsed().as_secs_f64();
        assert!(replies.iter().all(|r| matches!(r, Reply::Estimate { .. })));
        println!(
            "HIL link: {STREAM_FRAMES} estimate frames with {window} in flight in {seconds:.2} s = {:.0} frames/s",
            STREAM_FRAMES as f64 / seconds
        );
    }
    qemu.stop();
    Ok(())
}
