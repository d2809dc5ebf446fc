# Bare-metal Cortex-M3 build of csrc/ for the STM32F103ZET6, at -O2 and -Os,
# plus the same objects linked for QEMU's mps2-an385 (cross-check only).
#   make -C bench/cortex_m3            all images, with map files, in build/
#   make -C bench/cortex_m3 B=build/fixed FIXED=1
#                                      a variant (FIXED=1: pf_config.h's default
#                                      for this target; any other -D option
#                                      in EXTRA_CFLAGS) in its own directory;
#                                      m3bench.py --build-dir build/fixed
#                                      tabulates it
# The default image is the float build (FIXED=0, overriding pf_config.h's
# choice of fixed point for a core without FPU): its float rows measure the
# float code, and the fixed-point rows call the integer entry points
# (pf_paper_fx_update, pf_robust_fx_update, ...) directly.
# The module sources are compiled with csrc/numerics.flags and
# csrc/warnings.flags: the numerics flags the Python extension uses.
CC      := arm-none-eabi-gcc
SIZE    := arm-none-eabi-size
ROOT    := ../..
CSRC    := $(ROOT)/csrc
NUMERICS := $(shell cat $(CSRC)/numerics.flags)
WARNINGS := $(shell cat $(CSRC)/warnings.flags)
ARCH    := -mcpu=cortex-m3 -mthumb -mfloat-abi=soft
EXTRA_CFLAGS ?=
# FIXED is set here, not with ?=: only the command line (FIXED=1) changes it,
# never a FIXED variable that happens to be in the environment.
FIXED   = 0
CFLAGS  = $(ARCH) $(NUMERICS) $(WARNINGS) -ffunction-sections -fdata-sections -g -I$(CSRC) -I. $(HAVE) -DPF_FIXED=$(FIXED) $(EXTRA_CFLAGS)
LDFLAGS  = $(ARCH) --specs=nano.specs --specs=nosys.specs -nostartfiles -Wl,--gc-sections -L.

MODULE_SRC := $(sort $(wildcard $(CSRC)/*.c))
HARNESS_SRC := startup.c bench_shims.c bench_modules.c bench_main.c vectors.c
# Shims for the optional modules are compiled when the module exists.
HAVE    := $(foreach m,calib calib_imu sensors robust paper_fx,$(if $(wildcard $(CSRC)/pf_$(m).c),-DPF_BENCH_HAVE_$(shell echo $(m) | tr a-z A-Z)))
OPTS    := O2 Os
BOARDS  := stm32f103 qemu_an385
LD_stm32f103  := stm32f103ze.ld
LD_qemu_an385 := mps2_an385.ld

B := build
objs = $(addprefix $(B)/$(1)/,$(notdir $(MODULE_SRC:.c=.o)) $(HARNESS_SRC:.c=.o))
ELFS := $(foreach o,$(OPTS),$(foreach b,$(BOARDS),$(B)/$(b)_$(o).elf))

.PHONY: all clean
all: $(ELFS)

# The objects depend on $(B)/inputs, the compiler flags and a digest of every
# source, rewritten only when one of them changes: `make FIXED=1` (or other
# EXTRA_CFLAGS) into an existing build directory recompiles instead of
# keeping objects built with other options, and a source edited while a
# build was compiling it (an object newer than the edit but built from the
# old text: make compares file times only) is rebuilt by the next make.
.PHONY: FORCE
$(B)/inputs: FORCE
	@mkdir -p $(B); { echo '$(CFLAGS)'; cat $(MODULE_SRC) $(wildcard $(CSRC)/*.h) \
	  $(HARNESS_SRC) bench.h vectors.h | cksum; } > $@.new; \
	if cmp -s $@.new $@; then rm -f $@.new; else mv -f $@.new $@; fi

define opt_rules
$(B)/$(1)/%.o: $(CSRC)/%.c $(wildcard $(CSRC)/*.h) $(B)/inputs | $(B)/$(1)
	$$(CC) $$(CFLAGS) -$(1) -c $$< -o $$@
$(B)/$(1)/%.o: %.c bench.h vectors.h $(wildcard $(CSRC)/*.h) $(B)/inputs | $(B)/$(1)
	$$(CC) $$(CFLAGS) -$(1) -c $$< -o $$@
$(B)/$(1):
	mkdir -p $$@
endef
$(foreach o,$(OPTS),$(eval $(call opt_rules,$(o))))

define link_rule
$(B)/$(1)_$(2).elf: $(call objs,$(2)) $(LD_$(1)) sections.ld
	$$(CC) $$(LDFLAGS) -T $(LD_$(1)) -Wl,-Map=$$(@:.elf=.map) $(call objs,$(2)) -lm -o $$@
endef
$(foreach o,$(OPTS),$(foreach b,$(BOARDS),$(eval $(call link_rule,$(b),$(o)))))

clean:
	rm -rf $(B)
