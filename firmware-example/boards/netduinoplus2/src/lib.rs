//! The STM32F405 glue the board's two firmwares share (bare-metal targets only): USART1, the flash sectors of the
//! weight slots, and TIM2 for the control task.
#![no_std]

#[cfg(target_os = "none")]
mod chip;
#[cfg(target_os = "none")]
pub use chip::*;
