/* Sections of the example, shared by the part scripts (stm32f103c8.ld,
 * stm32f103cb.ld, stm32f103ze.ld), which define the FLASH, CALIB and RAM
 * regions of their part. */
ENTRY(Reset_Handler)

/* Stack at the top of SRAM (full descending); the linker checks that static
 * data leaves at least _min_stack bytes for it. */
_estack = ORIGIN(RAM) + LENGTH(RAM);
_min_stack = 0x1000;

/* The calibration area: the part's last two flash pages, outside FLASH so no
 * code or data can be placed there; _cal_page is the first of them, each
 * _cal_page_size bytes. */
_cal_page = ORIGIN(CALIB);
_cal_page_size = LENGTH(CALIB) / 2;

SECTIONS
{
    .isr_vector : ALIGN(4)
    {
        KEEP(*(.isr_vector))
    } > FLASH

    .text : ALIGN(4)
    {
        *(.text .text.*)
        *(.rodata .rodata.*)
        *(.glue_7) *(.glue_7t)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    _sidata = LOADADDR(.data);
    .data : ALIGN(4)
    {
        _sdata = .;
        *(.data .data.*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH

    .bss (NOLOAD) : ALIGN(4)
    {
        _sbss = .;
        *(.bss .bss.*)
        *(COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM

    ASSERT(_ebss + _min_stack <= _estack, "static data leaves too little stack")
    ASSERT(_sidata + (_edata - _sdata) <= ORIGIN(CALIB), "image overlaps the calibration area")
}
