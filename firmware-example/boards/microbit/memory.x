/* Memory layout of the firmware on the nRF51822 (BBC micro:bit; QEMU microbit): 256 KiB of flash in 1 KiB pages
 * at 0x0, 16 KiB of RAM at 0x20000000. FLASH is this firmware's budget, not the chip's size. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 64K
  /* The weight-blob slots (firmware_example::slots), four 1 KiB pages each, written through the NVMC. */
  BLOB  : ORIGIN = 0x00010000, LENGTH = 4K
  BLOB_B : ORIGIN = 0x00011000, LENGTH = 4K
  RAM   : ORIGIN = 0x20000000, LENGTH = 16K
}

__weight_blob_start = ORIGIN(BLOB);
__weight_blob_end = ORIGIN(BLOB) + LENGTH(BLOB);
__weight_blob_b_start = ORIGIN(BLOB_B);
__weight_blob_b_end = ORIGIN(BLOB_B) + LENGTH(BLOB_B);
