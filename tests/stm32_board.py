"""A behavioural model of the board the STM32F103 example runs on, for the
tests (there is no board): the image runs under Unicorn with models of

* I2C1 (RM0008 26.6, as far as a polling master uses it) and the register
  files of the chips behind it: MPU6050 (0x68), HMC5883L (0x1E) or
  QMC5883L (0x0D). A magnetometer on the MPU6050's auxiliary bus (GY-86,
  GY-87) answers only while the bypass is on (INT_PIN_CFG BYPASS_EN set,
  USER_CTRL I2C_MST_EN clear); an address nobody answers is not acknowledged;
* USART1: every transmitted byte captured, received bytes injected one per
  interrupt, as the RXNE interrupt delivers them;
* the flash controller (FPEC): unlock keys, half-word programming that
  refuses a non-erased target, page erase, lock; and a power cut after a
  chosen number of flash operations;
* RCC: the oscillators and the PLL are ready at once.

Interrupts are taken by calling their handlers with the registers saved and
restored around the call (the core's exception entry and return), between
runs of the main loop, which stops at its WFI. Bus flags are always ready:
this checks the firmware's register sequences and data paths, not timing.
So the firmware's busy-wait delay_ms() returns at once, recorded in
``Board.delays_ms`` as (ms, number of I2C register writes before it): the
model has no clock for it to wait on, and the 100 ms after the MPU6050's
reset would otherwise be 2 million emulated loop iterations per boot.
"""
import contextlib
import os
import re
import shutil
import subprocess

import numpy as np

PARTS = {
    "c8": {"flash": 64 * 1024, "ram": 20 * 1024, "page": 1024},
    "cb": {"flash": 128 * 1024, "ram": 20 * 1024, "page": 1024},
    "ze": {"flash": 512 * 1024, "ram": 64 * 1024, "page": 2048},
}
FLASH0, RAM0 = 0x08000000, 0x20000000
PAINT = 0xA5C3A5C3
UNICORN_LIMIT = 50_000_000


def tool(name):
    path = shutil.which(name)
    if path is None:
        raise FileNotFoundError(name)
    return path


def _cached(fn):
    """fn(elf) once per ELF file's path, size and modification time."""
    memo = {}

    def wrapper(elf):
        st = os.stat(elf)
        key = (os.path.abspath(elf), st.st_size, st.st_mtime_ns)
        if key not in memo:
            memo[key] = fn(elf)
        return memo[key]
    return wrapper


@_cached
def symbols(elf):
    out = subprocess.run([tool("arm-none-eabi-nm"), elf], capture_output=True, text=True,
                         check=True).stdout
    syms = {}
    for ln in out.splitlines():
        parts = ln.split()
        if len(parts) == 3:
            syms[parts[2]] = (int(parts[0], 16), parts[1])
        elif len(parts) == 2:
            syms[parts[1]] = (None, parts[0])
    return syms


@_cached
def wfi_address(elf):
    out = subprocess.run([tool("arm-none-eabi-objdump"), "-d", elf], capture_output=True,
                         text=True, check=True).stdout
    (line,) = [ln for ln in out.splitlines() if re.search(r"\twfi\b", ln)]
    return int(line.split(":")[0], 16)


@_cached
def flash_image(elf):
    """The ELF's loadable contents from the start of flash (objcopy -O binary)."""
    binp = elf + ".flash.bin"
    subprocess.run([tool("arm-none-eabi-objcopy"), "-O", "binary", elf, binp], check=True)
    with open(binp, "rb") as fh:
        return fh.read()


# ---- the chips ---------------------------------------------------------------------

class Mpu6050:
    ADDR = 0x68

    def __init__(self):
        self.regs = bytearray(128)
        self.regs[0x75] = 0x68      # WHO_AM_I
        self.regs[0x6B] = 0x40      # PWR_MGMT_1: asleep after reset

    @property
    def bypass(self):
        return bool(self.regs[0x37] & 0x02) and not self.regs[0x6A] & 0x20

    def read(self, reg):
        return self.regs[reg & 0x7F]

    def write(self, reg, val):
        self.regs[reg & 0x7F] = val


class Hmc5883l:
    ADDR = 0x1E

    def __init__(self):
        self.regs = bytearray(16)
        self.regs[10:13] = b"H43"

    def set_sample(self, data6, new):
        self.regs[3:9] = bytes(data6)
        self.regs[9] = 1 if new else 0

    def read(self, reg):
        return self.regs[reg & 0x0F]

    def write(self, reg, val):
        self.regs[reg & 0x0F] = val


class Qmc5883l:
    """Data registers 0..5 (X, Y, Z little-endian), status 6 (DRDY cleared by
    reading a data register), chip ID 0x0D = 0xFF, soft reset."""

    ADDR = 0x0D

    def __init__(self):
        self.regs = bytearray(16)
        self.regs[0x0D] = 0xFF
        self.resets = 0

    def set_sample(self, data6, status):
        self.regs[0:6] = bytes(data6)
        self.regs[6] = status

    def read(self, reg):
        reg &= 0x0F
        v = self.regs[reg]
        if reg < 6:
            self.regs[6] &= ~0x01
        return v

    def write(self, reg, val):
        reg &= 0x0F
        if reg == 0x0A and val & 0x80:        # SOFT_RST: registers to their defaults
            self.regs[:0x0D] = bytes(0x0D)
            self.resets += 1
            return
        self.regs[reg] = val


# ---- the peripherals -------------------------------------------------------------------

class I2C1:
    BASE = 0x40005400
    CR1, DR, SR1, SR2 = BASE, BASE + 0x10, BASE + 0x14, BASE + 0x18

    def __init__(self, mpu, mag, aux):
        self.mpu, self.mag, self.aux = mpu, mag, aux
        self.sb = self.addr = self.af = False
        self.dev = None
        self.reading = False
        self.have_ptr = False
        self.ptr = 0
        self.log = []                           # (addr, 'w', reg, value)
        self.nacks = 0

    def device(self, addr):
        if addr == Mpu6050.ADDR:
            return self.mpu
        if self.mag is not None and addr == self.mag.ADDR and (not self.aux or self.mpu.bypass):
            return self.mag
        return None

    def on_write(self, uc, address, value):
        if address == self.CR1:
            if value & (1 << 15):               # SWRST
                self.sb = self.addr = self.af = False
                self.dev = None
            if value & (1 << 8):                # START (also a repeated start)
                self.sb = True
            if value & (1 << 9) and not self.reading:  # STOP ends a write; a read
                self.dev = None                 # still delivers its last bytes
        elif address == self.SR1:
            if not value & (1 << 10):           # rc_w0: AF cleared
                self.af = False
        elif address == self.DR:
            if self.sb:                         # address phase
                self.sb = False
                addr, self.reading = value >> 1, bool(value & 1)
                self.dev = self.device(addr)
                if self.dev is None:
                    self.af = True              # nobody acknowledges
                    self.nacks += 1
                    return
                self.addr = True
                self.dev_addr = addr
                if not self.reading:
                    self.have_ptr = False
            elif self.dev is not None and not self.reading:
                if not self.have_ptr:
                    self.ptr, self.have_ptr = value, True
                else:
                    self.dev.write(self.ptr, value & 0xFF)
                    self.log.append((self.dev_addr, "w", self.ptr, value & 0xFF))
                    self.ptr += 1

    def on_read(self, uc, address):
        if address == self.CR1:                 # START / STOP self-clear
            return int.from_bytes(uc.mem_read(self.CR1, 4), "little") & ~((1 << 8) | (1 << 9))
        if address == self.SR1:
            v = 0
            if self.sb:
                v |= 1
            if self.addr:
                v |= 2
            if self.af:
                v |= 1 << 10
            if self.dev is not None and not self.addr:
                v |= (1 << 6) | (1 << 2) if self.reading else (1 << 7) | (1 << 2)
            return v
        if address == self.SR2:
            self.addr = False                   # SR1 then SR2 clears ADDR
            return 0
        if address == self.DR and self.reading and self.dev is not None:
            v = self.dev.read(self.ptr)
            self.ptr += 1
            return v
        return None


class Usart1:
    BASE = 0x40013800
    SR, DR, CR1 = BASE, BASE + 4, BASE + 0x0C

    def __init__(self):
        self.tx = bytearray()
        self.rx_byte = None

    def on_write(self, uc, address, value):
        if address == self.DR:
            self.tx.append(value & 0xFF)

    def on_read(self, uc, address):
        if address == self.SR:
            return (1 << 7) | (1 << 6) | ((1 << 5) if self.rx_byte is not None else 0)
        if address == self.DR:
            v, self.rx_byte = (self.rx_byte or 0), None
            return v
        return None


class PowerCut(Exception):
    pass


class Fpec:
    """Flash program / erase controller, and the flash array's write rules."""

    BASE = 0x40022000
    KEYR, SR, CR, AR = BASE + 4, BASE + 0x0C, BASE + 0x10, BASE + 0x14

    def __init__(self, board):
        self.board = board
        self.locked = True
        self.key_stage = 0
        self.cr = 0x80
        self.sr = 0
        self.ar = 0
        self.pending = []           # flash stores to judge: (addr, size, old bytes)
        self.ops = 0                # half-words programmed and pages erased
        self.cut_after = None       # power cut when ops reaches this
        self.violations = []        # writes outside the rules (the tests expect none)
        self.erased = []

    def _count(self):
        self.ops += 1
        if self.cut_after is not None and self.ops > self.cut_after:
            raise PowerCut()

    def on_flash_write(self, uc, address, size, value):
        old = bytes(uc.mem_read(address, size))
        self.pending.append((address, size, old, value))

    def settle(self, uc):
        """Judges the stores the core made to flash (Unicorn has already
        written them): allowed ones stay, the others are undone with PGERR."""
        pend, self.pending = self.pending, []
        for address, size, old, value in pend:
            ok = (not self.locked and self.cr & 1 and size == 2 and address % 2 == 0
                  and (old == b"\xff\xff" or value == 0))
            area = self.board.cal_page
            if ok and not area <= address < area + self.board.cal_size:
                self.violations.append(("program outside the calibration area", hex(address)))
            if ok:
                try:
                    self._count()
                except PowerCut:
                    uc.mem_write(address, old)
                    raise
            else:
                uc.mem_write(address, old)
                self.sr |= 1 << 2
                self.violations.append(("refused store", hex(address), size, old.hex()))

    def on_write(self, uc, address, value):
        self.settle(uc)
        if address == self.KEYR:
            if self.key_stage == 0 and value == 0x45670123:
                self.key_stage = 1
            elif self.key_stage == 1 and value == 0xCDEF89AB:
                self.locked, self.key_stage = False, 0
                self.cr &= ~0x80
            else:
                self.key_stage = 0
        elif address == self.CR:
            if self.locked:
                return
            self.cr = value & 0xFF
            if value & 0x80:
                self.locked = True
            if value & (1 << 6) and value & 2:     # STRT with PER
                self._erase(uc)
                self.cr &= ~(1 << 6)
        elif address == self.SR:
            self.sr &= ~(value & ((1 << 5) | (1 << 4) | (1 << 2)))
        elif address == self.AR:
            self.ar = value

    def _erase(self, uc):
        page = self.ar - self.ar % self.board.page
        if not self.board.cal_page <= page < self.board.cal_page + self.board.cal_size:
            self.violations.append(("erase outside the calibration area", hex(page)))
            return
        self.ops += 1
        if self.cut_after is not None and self.ops > self.cut_after:
            # a cut during the erase: half of the page erased
            uc.mem_write(page, b"\xff" * (self.board.page // 2))
            raise PowerCut()
        uc.mem_write(page, b"\xff" * self.board.page)
        self.erased.append(page)
        self.sr |= 1 << 5

    def on_read(self, uc, address):
        self.settle(uc)
        if address == self.SR:
            return self.sr
        if address == self.CR:
            return self.cr | (0x80 if self.locked else 0)
        return None


# ---- the board ---------------------------------------------------------------------------

class Board:
    """The example's image on a modelled board.

    ``part`` "c8" / "cb" / "ze"; ``mag`` None, "hmc5883l" or "qmc5883l";
    ``aux``: the magnetometer sits on the MPU6050's auxiliary bus (GY-86,
    GY-87) rather than on the main bus (GY-521 + GY-271 / GY-273);
    ``cal_page``: bytes the calibration area (the part's last two flash
    pages) holds at power-on, the rest erased (default: all erased).
    """

    def __init__(self, elf, part="c8", mag="hmc5883l", aux=True, cal_page=None):
        import unicorn
        from unicorn import arm_const
        self.unicorn, self.A = unicorn, arm_const
        self.elf = elf
        self.spec = PARTS[part]
        syms = symbols(elf)
        self.syms = {k: v[0] for k, v in syms.items()}
        self.page = self.spec["page"]
        self.cal_size = 2 * self.page
        self.cal_page = FLASH0 + self.spec["flash"] - self.cal_size
        uc = unicorn.Uc(unicorn.UC_ARCH_ARM, unicorn.UC_MODE_THUMB | unicorn.UC_MODE_MCLASS)
        uc.mem_map(FLASH0, self.spec["flash"])
        uc.mem_map(RAM0, self.spec["ram"])       # exactly the part's SRAM: beyond it faults
        uc.mem_map(0x40000000, 0x30000)        # APB1 / APB2 / AHB peripherals
        uc.mem_map(0xE0000000, 0x100000)       # system control space (NVIC)
        image = flash_image(elf)
        assert len(image) <= self.cal_page - FLASH0, "image reaches the calibration area"
        uc.mem_write(FLASH0, image)
        area = b"" if cal_page is None else bytes(cal_page)
        assert len(area) <= self.cal_size
        uc.mem_write(self.cal_page, area + b"\xff" * (self.cal_size - len(area)))
        self.mpu = Mpu6050()
        self.mag = {None: None, "hmc5883l": Hmc5883l, "qmc5883l": Qmc5883l}[mag]
        self.mag = self.mag() if self.mag else None
        self.i2c = I2C1(self.mpu, self.mag, aux)
        self.usart = Usart1()
        self.fpec = Fpec(self)
        for per in (self.i2c, self.usart, self.fpec):
            base = per.BASE
            uc.hook_add(unicorn.UC_HOOK_MEM_WRITE, self._w, per, begin=base, end=base + 0x24)
            uc.hook_add(unicorn.UC_HOOK_MEM_READ, self._r, per, begin=base, end=base + 0x24)
        uc.hook_add(unicorn.UC_HOOK_MEM_WRITE, self._flash_write,
                    begin=FLASH0, end=FLASH0 + self.spec["flash"] - 1)
        uc.hook_add(unicorn.UC_HOOK_MEM_READ, self._rcc, begin=0x40021000, end=0x40021008)
        self.delays_ms = []
        delay = self.syms.get("delay_ms")
        if delay is not None:
            uc.hook_add(unicorn.UC_HOOK_CODE, self._delay, begin=delay & ~1, end=delay & ~1)
        self.uc = uc
        self.wfi = wfi_address(elf)
        self.halt = self.syms["Default_Handler"]
        self.booted = False

    # -- hooks --
    def _w(self, uc, access, address, size, value, per):
        per.on_write(uc, address, value)

    def _r(self, uc, access, address, size, value, per):
        v = per.on_read(uc, address)
        if v is not None:
            uc.mem_write(address, int(v & 0xFFFFFFFF).to_bytes(4, "little"))

    def _flash_write(self, uc, access, address, size, value, data):
        self.fpec.on_flash_write(uc, address, size, value)

    def _rcc(self, uc, access, address, size, value, data):
        cr = int.from_bytes(uc.mem_read(0x40021000, 4), "little")
        uc.mem_write(0x40021000, (cr | (1 << 17) | (1 << 25)).to_bytes(4, "little"))
        cfgr = int.from_bytes(uc.mem_read(0x40021004, 4), "little")
        cfgr = (cfgr & ~0xC) | ((cfgr & 3) << 2)  # SWS follows SW
        uc.mem_write(0x40021004, cfgr.to_bytes(4, "little"))

    def _delay(self, uc, address, size, data):
        """delay_ms(ms) entered: record it, return to the caller."""
        self.delays_ms.append((uc.reg_read(self.A.UC_ARM_REG_R0), len(self.i2c.log)))
        uc.reg_write(self.A.UC_ARM_REG_PC, uc.reg_read(self.A.UC_ARM_REG_LR))

    def _run(self, start, until):
        try:
            self.uc.emu_start(start | 1, until, count=UNICORN_LIMIT)
        except PowerCut:
            self.uc.emu_stop()
            raise
        self.fpec.settle(self.uc)
        pc = self.uc.reg_read(self.A.UC_ARM_REG_PC)
        assert pc == until, f"stopped at {pc:#x}, not {until:#x}"

    # -- running --
    def boot(self):
        """Reset: the vector table's stack pointer, then Reset_Handler up to
        the main loop's first WFI. The stack area is painted first, so
        stack_used() can tell how deep the stack went."""
        sp0 = int.from_bytes(self.uc.mem_read(FLASH0, 4), "little")
        ebss = self.syms["_ebss"]
        self.uc.mem_write(ebss, PAINT.to_bytes(4, "little") * ((sp0 - ebss) // 4))
        self.uc.reg_write(self.A.UC_ARM_REG_SP, sp0)
        self._run(self.syms["Reset_Handler"], self.wfi)
        self.booted = True

    # What the core's exception entry stacks and its return unstacks (R4 to
    # R11 are the handler's to preserve, by the calling convention), and SP.
    _SAVED = ("R0", "R1", "R2", "R3", "R12", "LR", "PC", "XPSR", "SP")

    @contextlib.contextmanager
    def _exception(self):
        """The interrupted context saved on entry and restored on return."""
        uc, A = self.uc, self.A
        regs = [getattr(A, "UC_ARM_REG_" + r) for r in self._SAVED]
        batch = hasattr(uc, "reg_read_batch")  # Unicorn 2.1: one call for all
        saved = uc.reg_read_batch(regs) if batch else [uc.reg_read(r) for r in regs]
        try:
            yield
        finally:
            if batch:
                uc.reg_write_batch(list(zip(regs, saved)))
            else:
                for r, v in zip(regs, saved):
                    uc.reg_write(r, v)

    def _handle(self, handler):
        """Runs the handler to its return."""
        self.uc.reg_write(self.A.UC_ARM_REG_LR, self.halt | 1)
        self._run(self.syms[handler], self.halt)

    def irq(self, handler):
        """Takes an interrupt: the handler runs with the interrupted context
        saved and restored around it."""
        with self._exception():
            self._handle(handler)

    def main_loop(self):
        """One pass of the main loop: from the WFI back to it."""
        self._run(self.wfi + 2, self.wfi)

    def drain(self):
        """Lets USART1 send everything queued; returns the bytes sent."""
        # one TXE interrupt per byte, tail-chained while TXEIE stays set (no
        # main code runs in between, as on the core when an interrupt is
        # pending at exception return)
        with self._exception():
            while int.from_bytes(self.uc.mem_read(Usart1.CR1, 4), "little") & (1 << 7):
                self._handle("USART1_IRQHandler")
        out, self.usart.tx = bytes(self.usart.tx), bytearray()
        return out

    def receive(self, data):
        """Bytes arriving on PA10, one RXNE interrupt each, then a main-loop
        pass to act on them. Returns what the board sent meanwhile."""
        with self._exception():  # tail-chained, as in drain()
            for b in data:
                self.usart.rx_byte = b
                self._handle("USART1_IRQHandler")
        self.main_loop()
        return self.drain()

    def tick(self, imu_bytes, mag_bytes=None, mag_status=0):
        """One TIM2 interrupt with these register contents; returns what the
        board sent."""
        self.mpu.regs[0x3B:0x3B + 14] = bytes(imu_bytes)
        if isinstance(self.mag, Hmc5883l):
            self.mag.set_sample(mag_bytes, mag_status & 1)
        elif isinstance(self.mag, Qmc5883l):
            self.mag.set_sample(mag_bytes, mag_status)
        self.irq("TIM2_IRQHandler")
        self.main_loop()
        return self.drain()

    # -- reading the board --
    def read(self, sym, n):
        return bytes(self.uc.mem_read(self.syms[sym], n))

    def u8(self, sym):
        return self.read(sym, 1)[0]

    def attitude(self):
        """g_attitude: (q, euler + heading, counters dict)."""
        raw = self.read("g_attitude", 68)
        q = np.frombuffer(raw[:16], "<f4").copy()
        e = np.frombuffer(raw[16:32], "<f4").copy()
        steps, mag_steps, sat, rej, i2c = np.frombuffer(raw[36:56], "<u4")
        last, init = np.frombuffer(raw[56:64], "<i4")
        (chip,) = np.frombuffer(raw[64:68], "<u4")
        return q, e, dict(steps=int(steps), mag_steps=int(mag_steps), saturated=int(sat),
                          mag_rejected=int(rej), i2c_errors=int(i2c), last_status=int(last),
                          init_status=int(init), mag_chip=int(chip))

    def cal_page_bytes(self):
        """The calibration area: both pages."""
        return bytes(self.uc.mem_read(self.cal_page, self.cal_size))

    def stack_used(self):
        """Bytes of stack ever written since boot (the painted area's low end)."""
        sp0 = int.from_bytes(self.uc.mem_read(FLASH0, 4), "little")
        ebss = self.syms["_ebss"]
        area = bytes(self.uc.mem_read(ebss, sp0 - ebss))
        words = np.frombuffer(area, "<u4")
        touched = np.flatnonzero(words != PAINT)
        return 0 if touched.size == 0 else int(sp0 - (ebss + 4 * touched[0]))


def build(example_dir, out, part="c8", extra="", variables=()):
    """make -C example_dir PART=part BUILD=out EXTRA_CFLAGS=extra, and the
    make variables given ("PAPER=1"); returns (elf path, make's stdout)."""
    res = subprocess.run(["make", "-C", example_dir, f"PART={part}", f"BUILD={out}",
                          f"EXTRA_CFLAGS={extra}", *variables], capture_output=True, text=True)
    if res.returncode != 0 or "warning" in res.stderr.lower():
        raise RuntimeError(res.stdout + res.stderr)
    return os.path.join(out, "stm32_example.elf"), res.stdout
