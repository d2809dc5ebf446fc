/* STM32F103C8 ("blue pill"): 64 KB flash in 1 KB pages, 20 KB SRAM. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 62K
    CALIB (r)   : ORIGIN = 0x0800F800, LENGTH = 2K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 20K
}
INCLUDE sections.ld
