/* STM32F103ZET6: 512 KB flash at 0x08000000, 64 KB SRAM at 0x20000000
 * (RM0008, memory map). The image runs from flash; .data is copied to SRAM
 * by startup.c. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 512K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 64K
}
INCLUDE sections.ld
