/* Memory layout of the firmware on QEMU's mps2-an505 (Cortex-M33 in the Arm IoT Kit, secure state: the core boots
 * from the secure alias of SSRAM1 at 0x10000000, its initial secure VTOR). RAM is SSRAM2's secure alias. As on
 * mps2-an386 the lengths are this firmware's budgets, not the memories' sizes (4 MiB and 2 MiB). */
MEMORY
{
  FLASH : ORIGIN = 0x10000000, LENGTH = 64K
  /* The weight-blob slots (firmware_example::slots): SSRAM, modelled as NOR flash (rt::ram_flash). */
  BLOB  : ORIGIN = 0x10010000, LENGTH = 4K
  BLOB_B : ORIGIN = 0x10011000, LENGTH = 4K
  RAM   : ORIGIN = 0x38000000, LENGTH = 8K
}

__weight_blob_start = ORIGIN(BLOB);
__weight_blob_end = ORIGIN(BLOB) + LENGTH(BLOB);
__weight_blob_b_start = ORIGIN(BLOB_B);
__weight_blob_b_end = ORIGIN(BLOB_B) + LENGTH(BLOB_B);
