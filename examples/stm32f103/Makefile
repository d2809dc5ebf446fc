# STM32F103ZET6 example: MPU6050 + HMC5883L -> pyfusion attitude, no vendor HAL.
#   make -C examples/stm32f103            build/stm32_example.elf, .bin, .map; prints size
#   make -C examples/stm32f103 BUILD=dir  build elsewhere
#   make ... EXTRA_CFLAGS=-DPF_FIXED=0     the float filter instead of the
#                                          fixed-point default of this core
#                                          (csrc/pf_config.h)
# Flash build/stm32_example.bin at 0x08000000 (e.g. st-flash write
# build/stm32_example.bin 0x08000000, or OpenOCD `program ... verify reset`).
CC       := arm-none-eabi-gcc
OBJCOPY  := arm-none-eabi-objcopy
SIZE     := arm-none-eabi-size
CSRC     := ../../csrc
BUILD    ?= build
NUMERICS := $(shell cat $(CSRC)/numerics.flags)
WARNINGS := $(shell cat $(CSRC)/warnings.flags)
ARCH     := -mcpu=cortex-m3 -mthumb -mfloat-abi=soft
CFLAGS   := $(ARCH) -O2 $(NUMERICS) $(WARNINGS) -ffunction-sections -fdata-sections -g \
            -I. -I$(CSRC) $(EXTRA_CFLAGS)
LDFLAGS  := $(ARCH) --specs=nano.specs --specs=nosys.specs -nostartfiles -Wl,--gc-sections \
            -T stm32f103ze.ld
# all of csrc/ (the module's files depend on each other as it grows);
# --gc-sections keeps only what the application calls
LIB_SRC  := $(notdir $(sort $(wildcard $(CSRC)/*.c)))
APP_SRC  := main.c startup.c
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

$(BUILD)/stm32_example.elf: $(OBJS) stm32f103ze.ld
	$(CC) $(LDFLAGS) -Wl,-Map=$(@:.elf=.map) $(OBJS) -lm -o $@

$(BUILD)/stm32_example.bin: $(BUILD)/stm32_example.elf
	$(OBJCOPY) -O binary $< $@

size: $(BUILD)/stm32_example.elf
	$(SIZE) $<

clean:
	rm -rf $(BUILD)
