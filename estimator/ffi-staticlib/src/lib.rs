//! The estimator's C surface as a static library (`libinsideout_estimator.a`): the functions of `estimator::ffi`,
//! declared in `estimator/include/insideout.h`, plus a panic handler (never reached: decode and estimate have no
//! panicking path).
#![no_std]

pub use estimator::ffi::*;

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {
        core::hint::spin_loop();
    }
}
