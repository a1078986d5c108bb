//! Measures what decode + estimate cost a firmware.
//!
//! On a bare-metal target this is a program whose only code is decoding the golden blob into a `Model<6, 32>` and
//! one estimate; the blob sits in its own section, `.golden_blob`, so that `.text` and `.rodata` are the cost of the
//! code alone:
//!
//! ```sh
//! export CARGO_TARGET_DIR=/work/targets/est
//! cargo build -p estimator --release --example size_probe --target thumbv7em-none-eabihf
//! SIZE=$(rustc --print sysroot)/lib/rustlib/x86_64-unknown-linux-gnu/bin/llvm-size
//! $SIZE -A $CARGO_TARGET_DIR/thumbv7em-none-eabihf/release/examples/size_probe
//! # and: is any panic machinery linked? (prints nothing if none is)
//! $(dirname $SIZE)/llvm-nm -C $CARGO_TARGET_DIR/thumbv7em-none-eabihf/release/examples/size_probe | grep -i panic
//! ```
//!
//! The panic handler is an endless loop; the linker (rust-lld,
//! `--gc-sections`) keeps it only if some reachable code can panic, so `llvm-nm` finding no panic symbol shows that
//! decode + estimate have no panicking path. On the host this prints the RAM sizes of the types instead.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(target_os = "none")]
mod probe {
    use core::hint::black_box;

    /// The golden blob, in its own section so that llvm-size reports it apart from the code.
    #[link_section = ".golden_blob"]
    #[used]
    static BLOB: [u8; include_bytes!("../tests/fixtures/golden-v1.blob").len()] =
        *include_bytes!("../tests/fixtures/golden-v1.blob");

    /// Entry point: decode, then estimate forever (so nothing is optimised away).
    #[no_mangle]
    pub extern "C" fn _start() -> ! {
        let mut sink = 0u32;
        loop {
            let bytes: &[u8] = black_box(&BLOB[..]);
            let inputs = black_box([0.5_f32, 0.25, 1.0, -0.5, 2.0, 3.0]);
            match estimator::decode::<6, 32>(bytes) {
                Ok(model) => match model.estimate(&inputs) {
                    Ok(estimate) => sink = sink.wrapping_add(estimate.joint_angle_rad.to_bits()),
                    Err(_) => sink = sink.wrapping_add(1),
                },
                Err(_) => sink = sink.wrapping_add(2),
            }
            black_box(sink);
        }
    }

    #[panic_handler]
    fn panic(_: &core::panic::PanicInfo) -> ! {
        loop {
            black_box(());
        }
    }
}

#[cfg(not(target_os = "none"))]
fn main() {
    use core::mem::size_of;
    use estimator::{Model, Network, Provenance};
    println!(
        "size_of::<Model<6, 32>>()   = {} bytes",
        size_of::<Model<6, 32>>()
    );
    println!(
        "size_of::<Model<6, 16>>()   = {} bytes",
        size_of::<Model<6, 16>>()
    );
    println!(
        "size_of::<Model<12, 32>>()  = {} bytes",
        size_of::<Model<12, 32>>()
    );
    println!(
        "size_of::<Network<6, 32>>() = {} bytes",
        size_of::<Network<6, 32>>()
    );
    println!(
        "size_of::<Network<6, 15>>() = {} bytes",
        size_of::<Network<6, 15>>()
    );
    println!("size_of::<Provenance>()     = {} bytes", size_of::<Provenance>());
    println!("(host sizes: usize is 8 bytes here, 4 on a Cortex-M)");
}
