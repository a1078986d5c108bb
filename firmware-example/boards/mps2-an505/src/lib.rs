//! The mps2-an505 board's device vector table (bare-metal targets only; no PAC describes this FPGA image).
#![no_std]

#[cfg(target_os = "none")]
mod device {
    /// The IoT Kit's external interrupts (UART0 RX is line 32).
    const VECTOR_COUNT: usize = 48;

    extern "C" {
        fn DefaultHandler();
    }

    /// The device part of the vector table (cortex-m-rt's `device` feature): every external interrupt goes to
    /// `DefaultHandler` (none is enabled with a handler: the UART's only wakes the core from WFI).
    #[link_section = ".vector_table.interrupts"]
    #[no_mangle]
    #[used]
    pub static __INTERRUPTS: [unsafe extern "C" fn(); VECTOR_COUNT] = [DefaultHandler; VECTOR_COUNT];
}
