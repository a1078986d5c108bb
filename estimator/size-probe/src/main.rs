//! Measures what decode + estimate cost a firmware: a bare-metal program whose only code is decoding the golden
//! blob into a `Model<6, 32>` and estimating from it (feature `in-place`: with `decode_into` instead of `decode`).
//!
//! ```sh
//! export CARGO_TARGET_DIR=/work/targets/est
//! cargo build --release --manifest-path estimator/size-probe/Cargo.toml --target thumbv7em-none-eabihf
//! BIN=$(rustc --print sysroot)/lib/rustlib/x86_64-unknown-linux-gnu/bin
//! $BIN/llvm-size -A $CARGO_TARGET_DIR/thumbv7em-none-eabihf/release/estimator-size-probe
//! $BIN/llvm-nm -C $CARGO_TARGET_DIR/thumbv7em-none-eabihf/release/estimator-size-probe | grep -i panic
//! ```
//!
//! Sections: `.text` + `.rodata` are the code and its constants (flash); `.golden_blob` is the 587-byte blob;
//! `.probe_model_6_32` and `.probe_model_6_16` are `size_of::<Model<6, 32>>()` and `size_of::<Model<6, 16>>()` on
//! this target (the RAM a loaded model takes). The panic handler is an endless loop; the linker (rust-lld,
//! `--gc-sections`) keeps it only if reachable code can panic, so `llvm-nm` finding no panic symbol shows that
//! decode + estimate have no panicking path.
#![no_std]
#![no_main]

use core::hint::black_box;
use core::mem::MaybeUninit;

use estimator::Model;

/// The golden blob, in its own section so that llvm-size reports it apart from the code.
#[link_section = ".golden_blob"]
#[used]
static BLOB: [u8; include_bytes!("../../tests/fixtures/golden-v1.blob").len()] =
    *include_bytes!("../../tests/fixtures/golden-v1.blob");

/// Sized like a loaded default model; never used, only measured.
#[link_section = ".probe_model_6_32"]
#[used]
static MODEL_6_32: MaybeUninit<Model<6, 32>> = MaybeUninit::uninit();

/// Sized like a model with room for exactly the paper's 15 (up to 16) hidden units.
#[link_section = ".probe_model_6_16"]
#[used]
static MODEL_6_16: MaybeUninit<Model<6, 16>> = MaybeUninit::uninit();

/// Entry point: decode, then estimate forever (black_box keeps everything from being optimised away).
#[no_mangle]
pub extern "C" fn _start() -> ! {
    let mut sink = 0u32;
    loop {
        let bytes: &[u8] = black_box(&BLOB[..]);
        let inputs = black_box([0.5_f32, 0.25, 1.0, -0.5, 2.0, 3.0]);
        #[cfg(not(feature = "in-place"))]
        let decoded = estimator::decode::<6, 32>(bytes);
        #[cfg(feature = "in-place")]
        let mut model = Model::<6, 32>::empty();
        #[cfg(feature = "in-place")]
        let decoded = estimator::decode_into(bytes, None, &mut model).map(|()| &model);
        match decoded {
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
