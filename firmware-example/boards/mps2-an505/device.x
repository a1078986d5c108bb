/* cortex-m-rt's `device` feature INCLUDEs this file. The MPS2 boards have no PAC: their vector table,
 * firmware_example::rt::cmsdk_uart::__INTERRUPTS, sends every external interrupt to DefaultHandler itself. */
