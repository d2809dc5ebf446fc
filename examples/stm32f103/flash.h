/*
 * flash.h - erasing and programming the STM32F103's own flash (PM0075):
 * half-word programming, page erase, each verified by reading back.
 */
#ifndef EXAMPLE_FLASH_H
#define EXAMPLE_FLASH_H

#include <stdint.h>

/* Erases the page at addr (page aligned). 0, or -1 when the controller
 * reported an error or the page does not read back erased. */
int flash_erase_page(uint32_t addr, uint32_t page_size);

/* Programs n bytes (n even, addr half-word aligned, target erased) from p.
 * 0, or -1 on a controller error or a read-back mismatch. */
int flash_program(uint32_t addr, const uint8_t *p, uint32_t n);

#endif /* EXAMPLE_FLASH_H */
