//! Steps 2–3 of a 6-input network with the rational tanh, written for the Cortex-M4F's FPU (builds for
//! bare-metal hard-float Arm only: `cfg(m4_kernel)`, set by `build.rs`).
//!
//! The same operations as [`crate::Network`]'s Rust forward pass with [`crate::math::tanh_rational`], in the same
//! order and with the same rounding, so the bits are the same: `VMLA` rounds the product before adding (it is not
//! fused), and each unit computes aⱼ = b1ⱼ + W1ⱼ₀·x̃₀ + … + W1ⱼ₅·x̃₅, then tanh by Horner's rule on P and Q, then
//! ŷ + w2ⱼ·hⱼ. What the hand-written loop saves is instructions, not operations (counts: README, Measurements): one
//! `VLDM` loads a unit's six weights and one more the ten tanh coefficients (the compiler keeps the coefficients in
//! registers and so must copy each before every destructive `VMLA`).

#![allow(unsafe_code)]

use crate::math::{RATIONAL_CLAMP, RATIONAL_P, RATIONAL_Q};

/// P's coefficients then Q's, in the order one `VLDM` loads them (s16 = p0 … s20 = p4, s21 = q0 … s25 = q4).
static COEFFICIENTS: [f32; 10] = [
    RATIONAL_P[0],
    RATIONAL_P[1],
    RATIONAL_P[2],
    RATIONAL_P[3],
    RATIONAL_P[4],
    RATIONAL_Q[0],
    RATIONAL_Q[1],
    RATIONAL_Q[2],
    RATIONAL_Q[3],
    RATIONAL_Q[4],
];

// The saturation threshold is loaded as the immediate `#9.0` below.
const _: () = assert!(RATIONAL_CLAMP == 9.0);

/// ŷ = b2 + Σⱼ w2ⱼ · tanh(b1ⱼ + Σᵢ W1ⱼᵢ · x̃ᵢ) over the first `hidden` units of a 6-input network, for storage
/// whose rows hold at least six inputs. `None` (the caller takes the Rust path) unless `MAX_INPUTS` ≥ 6 and
/// 1 ≤ `hidden` ≤ `MAX_HIDDEN`.
#[inline]
pub(crate) fn hidden_and_output<const MAX_INPUTS: usize, const MAX_HIDDEN: usize>(
    w1: &[[f32; MAX_INPUTS]; MAX_HIDDEN],
    b1: &[f32; MAX_HIDDEN],
    w2: &[f32; MAX_HIDDEN],
    hidden: usize,
    scaled: &[f32; 6],
    b2: f32,
) -> Option<f32> {
    if MAX_INPUTS < 6 || hidden == 0 || hidden > MAX_HIDDEN {
        return None;
    }
    // Bytes from the end of one unit's six weights to the start of the next unit's row.
    let row_skip_bytes = (MAX_INPUTS - 6) * 4;
    let mut out = b2;
    // SAFETY: the loop runs `hidden` times (≥ 1) and reads, per unit, one f32 of `b1` and of `w2` and the first six f32
    // of one row of `w1` (rows are `MAX_INPUTS` ≥ 6 wide and contiguous), all within the arrays since
    // `hidden` ≤ `MAX_HIDDEN`; ten f32 of `COEFFICIENTS`; six of `scaled`. It writes `out` and restores every FPU
    // register it uses (rustc 1.95 refuses FPU register operands on this single-precision target, rust-lang/rust
    // #159976, so they cannot be declared), and its labels are numeric local ones, so inlining it twice is fine.
    unsafe {
        core::arch::asm!(
            "vpush {{s0-s26}}",
            "vldmia {x}, {{s0-s5}}",
            "vldr s6, [{o}]",
            "vmov.f32 s26, #9.0",
            "2:",
            "vldmia {b1}!, {{s7}}",
            "vldmia {w1}!, {{s8-s13}}",
            "add {w1}, {w1}, {skip}",
            "vmla.f32 s7, s8, s0",
            "vmla.f32 s7, s9, s1",
            "vmla.f32 s7, s10, s2",
            "vmla.f32 s7, s11, s3",
            "vmla.f32 s7, s12, s4",
            "vmla.f32 s7, s13, s5",
            // |a| > 9 (false for NaN): ±1.
            "vabs.f32 s14, s7",
            "vcmp.f32 s14, s26",
            "vmrs APSR_nzcv, fpscr",
            "bgt 4f",
            "vmul.f32 s14, s7, s7",
            "vldmia {c}, {{s16-s25}}",
            "vmla.f32 s19, s20, s14",
            "vmla.f32 s18, s19, s14",
            "vmla.f32 s17, s18, s14",
            "vmla.f32 s16, s17, s14",
            "vmla.f32 s24, s25, s14",
            "vmla.f32 s23, s24, s14",
            "vmla.f32 s22, s23, s14",
            "vmla.f32 s21, s22, s14",
            "vmul.f32 s16, s7, s16",
            "vdiv.f32 s16, s16, s21",
            "3:",
            "vldmia {w2}!, {{s15}}",
            "vmla.f32 s6, s15, s16",
            "subs {n}, {n}, #1",
            "bne 2b",
            "b 5f",
            "4:",
            "vmov.f32 s16, #1.0",
            "vmov.f32 s17, #-1.0",
            "vcmp.f32 s7, #0",
            "vmrs APSR_nzcv, fpscr",
            "it le",
            "vmovle.f32 s16, s17",
            "b 3b",
            "5:",
            "vstr s6, [{o}]",
            "vpop {{s0-s26}}",
            b1 = inout(reg) b1.as_ptr() => _,
            w1 = inout(reg) w1.as_ptr().cast::<f32>() => _,
            w2 = inout(reg) w2.as_ptr() => _,
            n = inout(reg) hidden => _,
            skip = in(reg) row_skip_bytes,
            c = in(reg) COEFFICIENTS.as_ptr(),
            x = in(reg) scaled.as_ptr(),
            o = in(reg) &mut out as *mut f32,
        );
    }
    Some(out)
}
