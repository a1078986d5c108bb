/* Memory layout of the firmware on QEMU's mps2-an386 (Cortex-M4F; SSRAM1 "code" memory at 0x0, SSRAM2 "data" memory
 * at 0x20000000). The lengths are this firmware's budgets, not the board's sizes (4 MiB each): the link fails if the
 * firmware outgrows 64 KiB of flash or 8 KiB of RAM (static data + stack). Porting to a real board: see README.md. */
MEMORY
{
  /* Code and read-only data. */
  FLASH : ORIGIN = 0x00000000, LENGTH = 64K
  /* The weight blob: its own region, written separately from the firmware (QEMU: -device loader; a board:
   * probe-rs download --binary-format bin --base-address 0x10000). Must match WEIGHT_BLOB_ADDRESS in src/lib.rs. */
  BLOB  : ORIGIN = 0x00010000, LENGTH = 4K
  /* Slot B of the weight updates (src/slots.rs): written by the firmware itself, never by the flasher. */
  BLOB_B : ORIGIN = 0x00011000, LENGTH = 4K
  /* .data, .bss and the stack (the stack starts at the top and grows down). */
  RAM   : ORIGIN = 0x20000000, LENGTH = 8K
}

/* Nothing is linked into BLOB: the ELF carries no segment there (even a NOLOAD output section would make a
 * zero-filled load segment, which QEMU's loader refuses to overlap with the blob, and a flasher would erase). The
 * firmware finds the region through these two symbols. */
__weight_blob_start = ORIGIN(BLOB);
__weight_blob_end = ORIGIN(BLOB) + LENGTH(BLOB);
__weight_blob_b_start = ORIGIN(BLOB_B);
__weight_blob_b_end = ORIGIN(BLOB_B) + LENGTH(BLOB_B);
