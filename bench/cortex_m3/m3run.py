"""Instruction-exact runner for Cortex-M3 firmware images under Unicorn.

    m = M3("bench/cortex_m3/build/stm32f103_O2.elf")
    buf = m.alloc_floats([...])
    r = m.call("bench_update", ctx, buf_in, buf_out, count="block", target="pf_fusion_update")
    r.ret, r.instr, r.cycles, r.stack_bytes, r.profile

The library the benchmark table (m3bench.py) and the firmware tests
(tests/firmware.py) both use: images (``image_path``, ``M3``), calls one at a
time or over rows of inputs (``M3.call``, ``M3.call_rows``), what the image
holds (``M3.struct_sizes``, ``M3.pf_fixed``, ``flash_by_module``).

Counting. Unicorn runs the image's own machine code (QEMU's TCG inside), so
every result is the firmware's. Two counters:

* "block": a basic-block hook; each block's instructions are decoded once
  with capstone and counted when the block runs. A translation block holds
  every instruction of an IT block, so instructions whose IT condition fails
  are counted too (they occupy the pipeline on the core).
* "exact": a per-instruction hook. Unicorn does not call it for instructions
  inside an IT block whose condition failed, so every IT
  instruction is decoded when it runs and the instructions of its block that
  were not reported are counted as skipped.

The tests prove the two counters agree, and that both agree with QEMU's
-icount SysTick (m3qemu.py). Counting runs from the target function's first
instruction to its return (including everything it calls: libgcc's soft
float, libm); without a target, the whole call is counted.

Cycles come from the Cortex-M3 timing model in m3timing.py: model
estimates, not measurements.

Memory map (STM32F103ZET6): flash 512 KB at the image's origin (0x08000000,
or 0 for the QEMU link), SRAM 64 KB at 0x20000000, and for host-supplied
arrays 4 MB of emulated external SRAM at 0x60000000 (the FSMC bank 1 address
of the ZET6), so traces of any length can be passed without touching the
chip's SRAM layout.
"""
import bisect
import os
import re
import struct
from collections import Counter, namedtuple

import numpy as np
from capstone import CS_ARCH_ARM, CS_MODE_MCLASS, CS_MODE_THUMB, Cs, arm
from elftools.elf.elffile import ELFFile
from unicorn import (UC_ARCH_ARM, UC_HOOK_BLOCK, UC_HOOK_CODE, UC_HOOK_INTR, UC_HOOK_MEM_READ,
                     UC_MODE_MCLASS, UC_MODE_THUMB, Uc)
from unicorn import arm_const as A

import m3timing

FLASH_SIZE = 512 * 1024
RAM_BASE, RAM_SIZE = 0x20000000, 64 * 1024
XRAM_BASE, XRAM_SIZE = 0x60000000, 4 * 1024 * 1024
SCS_BASE, SCS_SIZE = 0xE000E000, 0x1000
SYST_CVR = 0xE000E018
STACK_PAINT = 0xA5A5A5A5
PAINT_WORD = struct.pack("<I", STACK_PAINT)

HERE = os.path.dirname(os.path.abspath(__file__))
BUILD = os.path.join(HERE, "build")

CallResult = namedtuple("CallResult", "ret instr skipped cycles flash_reads taken stack_bytes "
                        "profile calls")


def image_path(opt="O2", board="stm32f103", build_dir=BUILD):
    """The ELF of the Makefile's image for `board` at -`opt` in build_dir."""
    return os.path.join(build_dir, "%s_%s.elf" % (board, opt))


class _Count:
    """Per-call counting state shared by the hooks."""
    __slots__ = ("entry", "active", "ret", "sp", "n", "skipped", "cmin", "ctyp", "cmax", "taken",
                 "prev", "flash_reads", "prof", "calls", "it_pending", "last", "last_ls",
                 "global_mode", "cur", "cur_n", "last16")

    def __init__(self, entry, global_mode=False):
        self.entry = entry
        self.active = global_mode
        self.global_mode = global_mode
        self.ret = None
        self.sp = None
        self.n = self.skipped = self.taken = self.flash_reads = 0
        self.cmin = self.ctyp = self.cmax = 0.0
        self.prev = None
        self.prof = Counter()
        self.calls = Counter()
        self.it_pending = []
        self.last = None
        self.last_ls = False
        self.cur = None
        self.cur_n = 0
        self.last16 = False


class M3:
    """One firmware image loaded into an emulated Cortex-M3."""

    def __init__(self, elf_path):
        self.path = elf_path
        with open(elf_path, "rb") as fh:
            elf = ELFFile(fh)
            self.symbols = {}
            self.sym_size = {}
            funcs = []
            for s in elf.get_section_by_name(".symtab").iter_symbols():
                t = s["st_info"]["type"]
                if t in ("STT_FUNC", "STT_OBJECT") and s.name:
                    addr = s["st_value"] & ~1 if t == "STT_FUNC" else s["st_value"]
                    self.symbols[s.name] = addr
                    self.sym_size[s.name] = s["st_size"]
                    if t == "STT_FUNC":
                        funcs.append((addr, s.name))
            for name in ("_estack", "_sstack", "_sdata", "_edata", "_sbss", "_ebss"):
                for s in elf.get_section_by_name(".symtab").get_symbol_by_name(name) or []:
                    self.symbols[name] = s["st_value"]
            segs = [(seg["p_paddr"], seg["p_vaddr"], seg.data(), seg["p_memsz"])
                    for seg in elf.iter_segments() if seg["p_type"] == "PT_LOAD"]
        funcs.sort()
        self._func_addr = [a for a, _ in funcs]
        self._func_name = [n for _, n in funcs]
        self.flash_base = min(p for p, _, d, _ in segs if d) & ~0xFFFFF
        self.uc = uc = Uc(UC_ARCH_ARM, UC_MODE_THUMB | UC_MODE_MCLASS)
        uc.ctl_set_cpu_model(A.UC_CPU_ARM_CORTEX_M3)
        uc.mem_map(self.flash_base, FLASH_SIZE)
        uc.mem_map(RAM_BASE, RAM_SIZE)
        uc.mem_map(XRAM_BASE, XRAM_SIZE)
        uc.mmio_map(SCS_BASE, SCS_SIZE, self._scs_read, None, self._scs_write, None)
        for paddr, vaddr, data, _ in segs:
            if data:
                uc.mem_write(paddr, data)
                if vaddr != paddr:
                    uc.mem_write(vaddr, data)  # .data as after the reset copy
        self._flash = bytes(uc.mem_read(self.flash_base, FLASH_SIZE))
        self._ram0 = bytes(uc.mem_read(RAM_BASE, RAM_SIZE))
        self.md = Cs(CS_ARCH_ARM, CS_MODE_THUMB | CS_MODE_MCLASS)
        self.md.detail = True
        self._blocks = {}
        self._insns = {}
        self._heap = XRAM_BASE
        self._st = None
        self._last_count = "none"
        self._stdout = []
        self.halt = self.symbols["bench_halt"]
        uc.hook_add(UC_HOOK_INTR, self._hook_intr)

    # ---- memory -----------------------------------------------------------

    def reset_ram(self):
        """SRAM as after reset (.data copied, .bss zero); frees host buffers."""
        self.uc.mem_write(RAM_BASE, self._ram0)
        self._heap = XRAM_BASE

    def alloc(self, nbytes, data=None):
        """Reserve nbytes (8-aligned) of external RAM; optionally fill it."""
        addr = self._heap
        self._heap += (nbytes + 7) & ~7
        if self._heap > XRAM_BASE + XRAM_SIZE:
            raise MemoryError("emulated external RAM exhausted")
        if data is not None:
            self.uc.mem_write(addr, bytes(data))
        return addr

    def alloc_array(self, a, dtype):
        a = np.ascontiguousarray(a, dtype=dtype)
        return self.alloc(a.nbytes, a.tobytes())

    def write(self, addr, a, dtype):
        self.uc.mem_write(addr, np.ascontiguousarray(a, dtype=dtype).tobytes())

    def read(self, addr, count, dtype):
        dt = np.dtype(dtype)
        return np.frombuffer(bytes(self.uc.mem_read(addr, count * dt.itemsize)), dtype=dt).copy()

    def sym(self, name):
        return self.symbols[name]

    def has(self, name):
        return name in self.symbols

    def func_at(self, addr):
        i = bisect.bisect_right(self._func_addr, addr) - 1
        return self._func_name[i] if i >= 0 else "?"

    # ---- decoding ---------------------------------------------------------

    def _decode(self, addr, size):
        off = addr - self.flash_base
        return list(self.md.disasm(self._flash[off:off + size], addr))

    def _insn(self, addr):
        ins = self._insns.get(addr)
        if ins is None:
            off = addr - self.flash_base
            ins = next(self.md.disasm(self._flash[off:off + 4], addr))
            cost = m3timing.classify(ins)
            ins = (ins, cost)
            self._insns[addr] = ins
        return ins

    def _block(self, addr, size):
        key = (addr, size)
        b = self._blocks.get(key)
        if b is None:
            insns = self._decode(addr, size)
            b = m3timing.BlockCost(insns)
            b.func = self.func_at(addr)
            b.is_entry = addr in self._entry_set()
            self._blocks[key] = b
        return b

    def _entry_set(self):
        s = getattr(self, "_entries", None)
        if s is None:
            s = self._entries = set(self._func_addr)
        return s

    # ---- hooks ------------------------------------------------------------

    def _hook_block(self, uc, addr, size, _):
        st = self._st
        prev = st.prev
        if prev is not None:
            if prev.kind == "always" or (prev.kind == "cond" and addr != prev.fallthrough):
                st.taken += 1
            st.prev = None
        if not st.active:
            if addr != st.entry:
                return
            st.active = True
            st.ret = uc.reg_read(A.UC_ARM_REG_LR) & ~1
            st.sp = uc.reg_read(A.UC_ARM_REG_SP)
        elif addr == st.ret and not st.global_mode and uc.reg_read(A.UC_ARM_REG_SP) == st.sp:
            st.active = False
            return
        b = self._block(addr, size)
        st.cur = b
        st.cur_n = st.n
        st.n += b.n
        st.cmin += b.cmin
        st.ctyp += b.ctyp
        st.cmax += b.cmax
        st.prof[b.func] += b.n
        if b.is_entry:
            st.calls[b.func] += 1
        st.prev = b

    def _hook_code(self, uc, addr, size, _):
        st = self._st
        pend = st.it_pending
        if pend:
            while pend and pend[0] != addr:
                pend.pop(0)
                if st.active:
                    st.skipped += 1
                    st.n += 1
                    st.cmin += 1
                    st.ctyp += 1
                    st.cmax += 1
            if pend:
                pend.pop(0)
        last = st.last
        if last is not None:
            if last.kind == "always" or (last.kind == "cond" and addr != st.prev):
                st.taken += 1
            st.last = None
        if not st.active:
            if addr != st.entry:
                return
            st.active = True
            st.ret = uc.reg_read(A.UC_ARM_REG_LR) & ~1
            st.sp = uc.reg_read(A.UC_ARM_REG_SP)
        elif addr == st.ret and not st.global_mode and uc.reg_read(A.UC_ARM_REG_SP) == st.sp:
            st.active = False
            st.it_pending = []
            return
        ins, c = self._insn(addr)
        cmin, ctyp, cmax = c.cmin, c.ctyp, c.cmax
        if c.ls and st.last_ls:
            cmin = ctyp = 1
        if c.it_len and not st.last16:
            cmin = 1  # IT folds only onto a preceding 16-bit instruction
        st.last_ls = c.ls
        st.last16 = ins.size == 2
        st.n += 1
        st.cmin += cmin
        st.ctyp += ctyp
        st.cmax += cmax
        name = self.func_at(addr)
        st.prof[name] += 1
        if addr in self._entry_set():
            st.calls[name] += 1
        if c.it_len:
            nxt, a = [], addr + ins.size
            for _k in range(c.it_len):
                i2, _c2 = self._insn(a)
                nxt.append(a)
                a += i2.size
            st.it_pending = nxt
        if c.kind is not None:
            st.last = c
            st.prev = addr + ins.size  # fall-through address

    def _hook_flash_read(self, uc, access, addr, size, value, _):
        if self._st.active:
            self._st.flash_reads += 1

    def _scs_read(self, uc, offset, size, _):
        if SCS_BASE + offset == SYST_CVR:
            # One tick per instruction: the count of instructions executed
            # before this load. The block counter has counted the whole
            # current block already; take back the part after the load.
            st = self._st
            n = 0
            if st is not None:
                n = st.n
                b = st.cur
                if b is not None and st.prev is b:
                    pc = uc.reg_read(A.UC_ARM_REG_PC) & ~1
                    n = st.cur_n + b.index_of(pc)
            return (-n) & 0xFFFFFF
        return 0

    def _scs_write(self, uc, offset, size, value, _):
        pass

    def _hook_intr(self, uc, intno, _):
        pc = uc.reg_read(A.UC_ARM_REG_PC)
        op = uc.reg_read(A.UC_ARM_REG_R0)
        arg = uc.reg_read(A.UC_ARM_REG_R1)
        if op == 0x04:  # SYS_WRITE0
            s = bytes(uc.mem_read(arg, 256)).split(b"\0", 1)[0]
            self._stdout.append(s.decode("ascii"))
        elif op == 0x18:  # SYS_EXIT
            uc.emu_stop()
        ins = bytes(uc.mem_read(pc & ~1, 2))
        if ins == b"\xab\xbe":  # still at the BKPT: step over it
            uc.reg_write(A.UC_ARM_REG_PC, (pc + 2) | 1)

    # ---- running ----------------------------------------------------------

    def _run(self, begin, until, count, entry, global_mode=False, max_instr=0):
        uc = self.uc
        hooks = []
        self._st = _Count(entry, global_mode)
        # Translated blocks keep the hooks they were translated with: code
        # translated during an uncounted run would run uncounted later (and
        # counted code would keep calling hooks). Start from an empty cache
        # whenever the set of hooks changes.
        if count != self._last_count:
            uc.ctl_flush_tb()
            self._last_count = count
        if count == "block":
            hooks.append(uc.hook_add(UC_HOOK_BLOCK, self._hook_block))
        elif count == "exact":
            hooks.append(uc.hook_add(UC_HOOK_CODE, self._hook_code))
        if count:
            hooks.append(uc.hook_add(UC_HOOK_MEM_READ, self._hook_flash_read, None,
                                     self.flash_base, self.flash_base + FLASH_SIZE - 1))
        try:
            uc.emu_start(begin | 1, until, count=max_instr)
        finally:
            for h in hooks:
                uc.hook_del(h)
        st = self._st
        # The return into `until` runs no hook: resolve the last branch here
        # (a conditional one can only have been taken, since we left).
        if count == "block" and st.prev is not None and st.prev.kind is not None:
            st.taken += 1
        elif count == "exact" and st.last is not None:
            st.taken += 1
        return st

    def call(self, fn, *args, count=None, target=None, paint=True):
        """Call function fn (name or address) with up to 4 register
        arguments: ints and pointers as they are, Python or numpy floats as
        float32 bits (the soft-float ABI passes floats in core registers).
        Returns a CallResult (counts None when count is None); ret is r0 as
        unsigned (s32() and f32() reinterpret it). target: the function whose
        instructions are counted (default fn)."""
        uc = self.uc
        addr = self.symbols[fn] if isinstance(fn, str) else fn
        entry = self.symbols[target] if isinstance(target, str) else (target or addr)
        if len(args) > 4:
            raise ValueError("at most 4 register arguments")
        for k, a in enumerate(args):
            if isinstance(a, (float, np.floating)):
                a = int(np.float32(a).view(np.uint32))
            uc.reg_write(A.UC_ARM_REG_R0 + k, int(a) & 0xFFFFFFFF)
        sp = self.symbols["_estack"]
        sstack = self.symbols["_sstack"]
        uc.reg_write(A.UC_ARM_REG_SP, sp)
        uc.reg_write(A.UC_ARM_REG_LR, self.halt | 1)
        if paint:
            uc.mem_write(sstack, PAINT_WORD * ((sp - sstack) // 4))
        st = self._run(addr, self.halt, count, entry)
        ret = uc.reg_read(A.UC_ARM_REG_R0)
        stack = None
        if paint:
            words = np.frombuffer(bytes(uc.mem_read(sstack, sp - sstack)), dtype="<u4")
            used = np.nonzero(words != STACK_PAINT)[0]
            low = sstack + 4 * int(used[0]) if used.size else sp
            stack = (st.sp if st.sp is not None else sp) - low
        if not count:
            return CallResult(ret, None, None, None, None, None, stack, None, None)
        taken = st.taken
        pmin, ptyp, pmax = m3timing.taken_cycles()
        cyc = (st.cmin + pmin * taken, st.ctyp + ptyp * taken, st.cmax + pmax * taken)
        return CallResult(ret, st.n, st.skipped, cyc, st.flash_reads, taken, stack,
                          dict(st.prof), dict(st.calls))

    def call_rows(self, fn, ctx, rows, count="block", target=None, n_out=4):
        """fn(ctx, in, out) once per row of `rows` (each row's bytes are
        written to `in`, a 256-byte buffer; `out` holds 512 bytes): the
        CallResults and the first n_out float32 of `out` after each call
        ((N, n_out) array)."""
        inb, outb = self.alloc(256), self.alloc(512)
        res, outs = [], []
        for x in rows:
            self.uc.mem_write(inb, np.ascontiguousarray(x).tobytes())
            res.append(self.call(fn, ctx, inb, outb, count=count, target=target))
            outs.append(self.read(outb, n_out, np.float32))
        return res, np.array(outs).reshape(len(res), n_out)

    def struct_sizes(self):
        """{type: bytes} of the state structs (the image's bench_sizeof_*)."""
        return {k[len("bench_sizeof_"):]: int(self.read(v, 1, np.uint32)[0])
                for k, v in sorted(self.symbols.items()) if k.startswith("bench_sizeof_")}

    def pf_fixed(self):
        """The PF_FIXED the image was compiled with (bench_config_pf_fixed),
        or None."""
        if not self.has("bench_config_pf_fixed"):
            return None
        return int(self.read(self.sym("bench_config_pf_fixed"), 1, np.uint32)[0])

    def run_main(self, count="block", max_instr=50_000_000):
        """Reset and run the image's main: SysTick counts one tick per
        instruction, semihosting output is collected. Returns the lines."""
        uc = self.uc
        self.reset_ram()
        self._stdout = []
        words = struct.unpack("<2I", self._flash[:8])
        uc.reg_write(A.UC_ARM_REG_SP, words[0])
        uc.reg_write(A.UC_ARM_REG_LR, self.halt | 1)
        self._run(words[1] & ~1, self.halt, count, None, global_mode=True, max_instr=max_instr)
        self.main_stack_bytes = self.stack_high_water()
        return "".join(self._stdout).splitlines()

    def stack_high_water(self):
        """Bytes of stack used since it was painted (by startup.c's reset
        handler or by call()): top of RAM minus the lowest changed word."""
        sstack, estack = self.symbols["_sstack"], self.symbols["_estack"]
        words = np.frombuffer(bytes(self.uc.mem_read(sstack, estack - sstack)), dtype="<u4")
        used = np.nonzero(words != STACK_PAINT)[0]
        return estack - (sstack + 4 * int(used[0])) if used.size else 0


def s32(x):
    """An r0 return value as a signed 32-bit integer."""
    return x - (1 << 32) if x & 0x80000000 else x


def f32(x):
    """An r0 return value as the float32 it holds."""
    return np.uint32(x).view(np.float32)


def flash_by_module(map_path):
    """{group: {'text', 'rodata', 'data', 'bss', 'other'}} bytes from a GNU
    ld map file; groups are the csrc modules (pf_fusion, ...), libgcc,
    newlib's libm and libc, and the harness objects."""
    text = open(map_path).read()
    text = text[text.index("Linker script and memory map"):]
    out = {}
    pat = re.compile(r"^\s+(0x[0-9a-f]+)\s+(0x[0-9a-f]+)\s+(\S+)$")
    name = None
    for ln in text.splitlines():
        mm = re.match(r"^ (\.[\w.$]+|COMMON)(.*)$", ln)
        if mm:
            name = mm.group(1)
            rest = mm.group(2)
            if not rest.strip():
                continue
            ln = rest
        pm = pat.match(ln)
        if not pm or name is None:
            name = None
            continue
        size, obj = int(pm.group(2), 16), pm.group(3)
        if size == 0 or "*" in obj:
            continue
        kind = ("text" if name.startswith(".text") else "rodata" if name.startswith(".rodata")
                else "data" if name.startswith(".data") else "bss"
                if name.startswith((".bss", "COMMON")) else "other")
        base = os.path.basename(obj)
        if "libgcc" in obj:
            group = "libgcc (soft float)"
        elif "libm" in obj:
            group = "newlib libm"
        elif "libc" in obj:
            group = "newlib libc"
        elif base.startswith("pf_"):
            group = base[:-2]
        else:
            group = "harness (" + base + ")"
        g = out.setdefault(group, dict(text=0, rodata=0, data=0, bss=0, other=0))
        g[kind] += size
        name = None
    return out
