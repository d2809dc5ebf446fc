"""Cortex-M3 cycle model from instruction traces.

The cycle counts of the ARM Cortex-M3 Technical Reference Manual (r2p1,
table 3-1 "Cortex-M3 instruction set summary", and section 3.3 "Load/store
timings"), applied per executed instruction:

  data processing, shifts, bit fields, MOVW/MOVT, CLZ, REV, IT ... 1
  MUL 1; MLA, MLS 2; UMULL/SMULL 3..5; UMLAL/SMLAL 4..7 (early termination)
  UDIV/SDIV 2..12 (early termination)
  LDR/STR (single) 2, or 1 when it follows another single load/store that
      its address does not depend on (the address and data phases pipeline)
  LDRD/STRD 3; LDM/STM/PUSH/POP 1 + N registers
  taken branch (B, BL, BX, BLX, CBZ/CBNZ taken, POP/LDM/LDR into PC, data
      processing into PC) + P, with P = 1..3 pipeline refill cycles
  conditional branch not taken 1; TBB/TBH 2 + P
  IT 1, or 0 when folded onto the preceding 16-bit instruction
  an instruction skipped by its IT condition 1 (the per-instruction counter
      knows which were skipped; the block counter costs them as executed,
      which for the libgcc code measured here changes nothing)

Three figures are produced: "min" (every range at its low end, loads
pipelined, P = 1, IT folded), "typ" (P = 2, loads pipelined as above,
multiplies and divides at the midpoint), "max" (no pipelining, P = 3, every
range at its high end). These are model estimates; only instruction counts
are exact.

72 MHz STM32F103 variant: at 72 MHz the flash needs 2 wait states (RM0008,
FLASH_ACR LATENCY). The prefetch buffer (2 x 64 bit) hides them for
sequential code, so the model adds 2 cycles per non-sequential instruction
fetch (every taken branch) and 2 cycles per data read from flash (literal
pools, constant tables: counted by the runner's memory hook).
"""
from collections import namedtuple

from capstone import arm

P_MIN, P_TYP, P_MAX = 1, 2, 3
FLASH_WS = 2  # wait states at 72 MHz

# Per-instruction static cost: (min, typ, max) when executed and not taken,
# extra = cycles added on a taken branch before P, kind = None | "always" |
# "cond", ls = single load/store (for pipelining), folded_it = IT folding.
Cost = namedtuple("Cost", "cmin ctyp cmax kind ls it_len")

_LS_SINGLE = {arm.ARM_INS_LDR, arm.ARM_INS_LDRB, arm.ARM_INS_LDRH, arm.ARM_INS_LDRSB,
              arm.ARM_INS_LDRSH, arm.ARM_INS_STR, arm.ARM_INS_STRB, arm.ARM_INS_STRH,
              arm.ARM_INS_LDREX, arm.ARM_INS_STREX}
_LS_DOUBLE = {arm.ARM_INS_LDRD, arm.ARM_INS_STRD}
_LS_MULTI = {arm.ARM_INS_LDM, arm.ARM_INS_LDMDB, arm.ARM_INS_STM, arm.ARM_INS_STMDB,
             arm.ARM_INS_PUSH, arm.ARM_INS_POP}
_BRANCH = {arm.ARM_INS_B, arm.ARM_INS_BL, arm.ARM_INS_BX, arm.ARM_INS_BLX}
_CB = {arm.ARM_INS_CBZ, arm.ARM_INS_CBNZ}
_TB = {arm.ARM_INS_TBB, arm.ARM_INS_TBH}
_MUL1 = {arm.ARM_INS_MUL}
_MUL2 = {arm.ARM_INS_MLA, arm.ARM_INS_MLS}
_MULL = {arm.ARM_INS_UMULL, arm.ARM_INS_SMULL}
_MLAL = {arm.ARM_INS_UMLAL, arm.ARM_INS_SMLAL}
_DIV = {arm.ARM_INS_UDIV, arm.ARM_INS_SDIV}
_SYS = {arm.ARM_INS_MRS, arm.ARM_INS_MSR}


def _writes_pc(insn):
    try:
        _, written = insn.regs_access()
    except Exception:  # pragma: no cover - capstone without detail
        return False
    return arm.ARM_REG_PC in written


def classify(insn):
    """Static cost of one capstone instruction (Thumb, detail on)."""
    i = insn.id
    cond = insn.cc not in (arm.ARM_CC_AL, arm.ARM_CC_INVALID)
    if i == arm.ARM_INS_IT:
        return Cost(0, 1, 1, None, False, len(insn.mnemonic) - 1)
    if i in _BRANCH:
        # BL/BLX are never conditional in Thumb-2 outside IT; B<cc> is.
        return Cost(1, 1, 1, "cond" if cond else "always", False, 0)
    if i in _CB:
        return Cost(1, 1, 1, "cond", False, 0)
    if i in _TB:
        return Cost(2, 2, 2, "always", False, 0)
    if i in _LS_MULTI:
        n = sum(1 for op in insn.operands if op.type == arm.ARM_OP_REG)
        if i in (arm.ARM_INS_LDM, arm.ARM_INS_LDMDB, arm.ARM_INS_STM, arm.ARM_INS_STMDB):
            n -= 1  # the base register is not transferred
        kind = ("cond" if cond else "always") if _writes_pc(insn) else None
        return Cost(1 + n, 1 + n, 1 + n, kind, False, 0)
    if i in _LS_DOUBLE:
        return Cost(3, 3, 3, None, False, 0)
    if i in _LS_SINGLE:
        if _writes_pc(insn):
            return Cost(2, 2, 2, "cond" if cond else "always", False, 0)
        return Cost(2, 2, 2, None, True, 0)
    if i in _MUL1:
        return Cost(1, 1, 1, None, False, 0)
    if i in _MUL2:
        return Cost(2, 2, 2, None, False, 0)
    if i in _MULL:
        return Cost(3, 4, 5, None, False, 0)
    if i in _MLAL:
        return Cost(4, 5.5, 7, None, False, 0)
    if i in _DIV:
        return Cost(2, 7, 12, None, False, 0)
    if i in _SYS:
        return Cost(1, 2, 2, None, False, 0)
    if _writes_pc(insn):
        return Cost(1, 1, 1, "cond" if cond else "always", False, 0)
    return Cost(1, 1, 1, None, False, 0)


class BlockCost:
    """The static part of a basic block's cost, and how it ends."""
    __slots__ = ("n", "cmin", "ctyp", "cmax", "kind", "fallthrough", "func", "is_entry", "addrs")

    def __init__(self, insns):
        self.n = len(insns)
        self.addrs = [ins.address for ins in insns]
        self.cmin = self.ctyp = self.cmax = 0.0
        prev_ls = False
        prev_16 = False
        for k, ins in enumerate(insns):
            c = classify(ins)
            cmin, ctyp, cmax = c.cmin, c.ctyp, c.cmax
            if c.ls and prev_ls:
                cmin, ctyp = 1, 1  # pipelined behind the previous load/store
            if ins.id == arm.ARM_INS_IT and not prev_16:
                cmin = 1  # folding needs a preceding 16-bit instruction
            self.cmin += cmin
            self.ctyp += ctyp
            self.cmax += cmax
            prev_ls = c.ls
            prev_16 = ins.size == 2
        last = insns[-1] if insns else None
        self.kind = classify(last).kind if last is not None else None
        self.fallthrough = (last.address + last.size) if last is not None else None


    def index_of(self, addr):
        """Instructions of the block before address addr."""
        return self.addrs.index(addr)


def taken_cycles():
    """Cycles a taken branch adds: (min, typ, max) = P."""
    return P_MIN, P_TYP, P_MAX
