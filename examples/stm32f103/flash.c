/*
 * flash.c - the flash program / erase controller (FPEC, PM0075 section 2.3).
 *
 * The controller is unlocked for each operation and locked again after, so
 * a stray write elsewhere in the program cannot reach the flash. While it
 * erases or programs, instruction fetches from flash wait: the CPU (and the
 * sensor interrupt) stalls for the duration (data sheet: 20 to 40 ms for a
 * page erase, 40 to 70 us per half-word), so a few samples are missed while
 * a calibration is stored.
 */
#include "flash.h"

#include "stm32f103.h"

#define REG16(addr) (*(volatile uint16_t *)(uintptr_t)(addr))

static void flash_unlock(void)
{
    if ((FLASH_CR & FLASH_CR_LOCK) != 0u) {
        FLASH_KEYR = FLASH_KEY1;
        FLASH_KEYR = FLASH_KEY2;
    }
}

static int flash_wait(void)
{
    uint32_t sr;
    while ((FLASH_SR & FLASH_SR_BSY) != 0u) {
    }
    sr = FLASH_SR;
    FLASH_SR = FLASH_SR_EOP | FLASH_SR_PGERR | FLASH_SR_WRPRTERR; /* write 1 to clear */
    return (sr & (FLASH_SR_PGERR | FLASH_SR_WRPRTERR)) != 0u ? -1 : 0;
}

int flash_erase_page(uint32_t addr, uint32_t page_size)
{
    uint32_t i;
    int rc;
    flash_unlock();
    (void)flash_wait();
    FLASH_CR |= FLASH_CR_PER;
    FLASH_AR = addr;
    FLASH_CR |= FLASH_CR_STRT;
    rc = flash_wait();
    FLASH_CR &= ~FLASH_CR_PER;
    FLASH_CR |= FLASH_CR_LOCK;
    for (i = 0u; rc == 0 && i < page_size; i += 2u) {
        if (REG16(addr + i) != 0xFFFFu) {
            rc = -1;
        }
    }
    return rc;
}

int flash_program(uint32_t addr, const uint8_t *p, uint32_t n)
{
    uint32_t i;
    int rc = 0;
    flash_unlock();
    (void)flash_wait();
    FLASH_CR |= FLASH_CR_PG;
    for (i = 0u; rc == 0 && i < n; i += 2u) {
        uint16_t v = (uint16_t)(p[i] | (uint32_t)p[i + 1u] << 8);
        REG16(addr + i) = v;
        rc = flash_wait();
        if (rc == 0 && REG16(addr + i) != v) {
            rc = -1;
        }
    }
    FLASH_CR &= ~FLASH_CR_PG;
    FLASH_CR |= FLASH_CR_LOCK;
    return rc;
}
