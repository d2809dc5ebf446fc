/* QEMU's mps2-an385 board (Cortex-M3): code memory (ZBT SSRAM1, 4 MB) at
 * 0x00000000, data memory at 0x20000000. Used only for the QEMU cross-check:
 * the same objects as the STM32 image, linked at other addresses. RAM is
 * limited to the STM32F103's 64 KB so both images have the same layout. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 512K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 64K
}
INCLUDE sections.ld
