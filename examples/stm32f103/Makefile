# STM32F103 example: MPU6050 + HMC5883L / QMC5883L -> pyfusion attitude over
# USART1, no vendor HAL.
#   make -C examples/stm32f103               blue pill, STM32F103C8 (64 KB / 20 KB)
#   make -C examples/stm32f103 PART=cb       STM32F103CB (128 KB / 20 KB)
#   make -C examples/stm32f103 PART=ze       STM32F103ZE (512 KB / 64 KB)
#   make ... BUILD=dir                       build elsewhere (default build/PART)
#   make ... EXTRA_CFLAGS=-DPF_FIXED=0       the float filter instead of the
#                                            fixed-point default of this core
#                                            (csrc/pf_config.h)
#   make ... PAPER=1                         the paper's mode compiled in too
#                                            (-DPF_EXAMPLE_MODE=PF_FUSION_MODE_PAPER
#                                            to run it)
# Output: BUILD/stm32_example.elf, .bin (flash it at 0x08000000), .map, and
# the size printed. The part's last two flash pages hold the calibration.
CC       := arm-none-eabi-gcc
OBJCOPY  := arm-none-eabi-objcopy
SIZE     := arm-none-eabi-size
CSRC     := ../../csrc
PART     ?= c8
BUILD    ?= build/$(PART)
LDSCRIPT := stm32f103$(PART).ld
ifeq ($(wildcard $(LDSCRIPT)),)
$(error PART=$(PART): no $(LDSCRIPT); use c8, cb or ze)
endif
NUMERICS := $(shell cat $(CSRC)/numerics.flags)
WARNINGS := $(shell cat $(CSRC)/warnings.flags)
ARCH     := -mcpu=cortex-m3 -mthumb -mfloat-abi=soft
# -Os and the robust mode only: the default image must leave half of a C8's
# 64 KB to the application
OPT      ?= -Os
PAPER    ?= 0
CFLAGS   := $(ARCH) $(OPT) $(NUMERICS) $(WARNINGS) -ffunction-sections -fdata-sections -g \
            -DPF_FUSION_PAPER=$(PAPER) -I. -I$(CSRC) $(EXTRA_CFLAGS)
LDFLAGS  := $(ARCH) --specs=nano.specs --specs=nosys.specs -nostartfiles -Wl,--gc-sections \
            -L. -T $(LDSCRIPT)
# all of csrc/ (the module's files depend on each other as it grows);
# --gc-sections keeps only what the application calls
LIB_SRC  := $(notdir $(sort $(wildcard $(CSRC)/*.c)))
APP_SRC  := main.c startup.c i2c.c uart.c flash.c
OBJS     := $(addprefix $(BUILD)/,$(LIB_SRC:.c=.o) $(APP_SRC:.c=.o))
HDRS     := $(wildcard $(CSRC)/*.h) $(wildcard *.h)

.PHONY: all clean size
all: $(BUILD)/stm32_example.bin size

$(BUILD)/%.o: $(CSRC)/%.c $(HDRS) | $(BUILD)
	$(CC) $(CFLAGS) -c $< -o $@
$(BUILD)/%.o: %.c $(HDRS) | $(BUILD)
	$(CC) $(CFLAGS) -c $< -o $@
$(BUILD):
	mkdir -p $@

$(BUILD)/stm32_example.elf: $(OBJS) $(LDSCRIPT) sections.ld
	$(CC) $(LDFLAGS) -Wl,-Map=$(@:.elf=.map) $(OBJS) -lm -o $@

$(BUILD)/stm32_example.bin: $(BUILD)/stm32_example.elf
	$(OBJCOPY) -O binary $< $@

size: $(BUILD)/stm32_example.elf
	$(SIZE) $<

clean:
	rm -rf build
