/* MPS2-AN386 as QEMU models it (hw/arm/mps2.c, shared with the AN385):
 *   0x0000_0000 .. 0x003F_FFFF  ZBT SSRAM1 (4 MB): code, vector table at 0
 *   0x2000_0000 .. 0x203F_FFFF  ZBT SSRAM2&3 (4 MB): data, bss, stack
 * (plus 16 MB PSRAM at 0x2100_0000, unused). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
