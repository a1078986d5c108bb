/* Memory layout of the firmware on the STM32G431CB (ST's B-G431B-ESC1 motor-control kit): 128 KiB of flash at
 * 0x08000000 in 2 KiB pages, 32 KiB of SRAM (SRAM1 16 KiB at 0x20000000). The two weight-blob slots are 4 KiB
 * (two pages) each right after the firmware's budget. QEMU has no model of this chip: this board builds and links
 * only; its size is in ./ci.sh's table. */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 64K
  BLOB  : ORIGIN = 0x08010000, LENGTH = 4K
  BLOB_B : ORIGIN = 0x08011000, LENGTH = 4K
  RAM   : ORIGIN = 0x20000000, LENGTH = 16K
}

__weight_blob_start = ORIGIN(BLOB);
__weight_blob_end = ORIGIN(BLOB) + LENGTH(BLOB);
__weight_blob_b_start = ORIGIN(BLOB_B);
__weight_blob_b_end = ORIGIN(BLOB_B) + LENGTH(BLOB_B);
