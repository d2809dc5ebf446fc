/* STM32F103C8 ("blue pill"): 64 KB flash in 1 KB pages, 20 KB SRAM. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 63K
    CALIB (r)   : ORIGIN = 0x0800FC00, LENGTH = 1K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 20K
}
INCLUDE sections.ld
