/* cortex-m-rt's `device` feature INCLUDEs this file: the interrupt handlers the vector table names
 * (src/lib.rs, __INTERRUPTS), DefaultHandler unless a firmware defines one (the control firmware binds both). */
PROVIDE(UART0RX = DefaultHandler);
PROVIDE(TIMER0 = DefaultHandler);
