/* Memory layout of the firmware on the STM32F405 (1 MiB flash at 0x08000000 in sectors of 4 x 16, 64 and 7 x 128
 * KiB; 128 KiB SRAM at 0x20000000; QEMU netduinoplus2). The firmware takes sectors 0-2 (48 KiB), the two
 * weight-blob slots sectors 3 (16 KiB) and 4 (64 KiB: a slot must be erasable alone, and slot B 16 KiB after
 * slot A), so flashing the firmware never erases the weights. The lengths are this firmware's budgets. */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 48K
  /* Sector 3: slot A (firmware_example::slots uses its first 4 KiB). */
  BLOB  : ORIGIN = 0x0800C000, LENGTH = 16K
  /* Sector 4: slot B (its first 4 KiB; the rest of the sector stays unused). */
  BLOB_B : ORIGIN = 0x08010000, LENGTH = 64K
  RAM   : ORIGIN = 0x20000000, LENGTH = 8K
}

__weight_blob_start = ORIGIN(BLOB);
__weight_blob_end = ORIGIN(BLOB) + LENGTH(BLOB);
__weight_blob_b_start = ORIGIN(BLOB_B);
__weight_blob_b_end = ORIGIN(BLOB_B) + LENGTH(BLOB_B);
