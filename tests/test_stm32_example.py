"""The flashable STM32F103 example (examples/stm32f103/) builds for each
part with the project's numerics and warning flags (warnings are errors);
each variant's memory map matches its part (flash, SRAM, the calibration
page, the stack inside the SRAM); the default (C8) image leaves half of
its 64 KB flash free; no double precision; a complete vector table. Sizes
are printed (pytest -s) for the README.

On the STM32F103 (no FPU) csrc/pf_config.h makes PF_FIXED=1 the default, so
the example as shipped runs the fixed-point filter; it is also built with
-DPF_FIXED=0 (the float code). Each build is compared with the host build of
the same setting.

There is no board. The image is booted on the modelled board of
tests/stm32_board.py: the start-up register writes are checked for each
sensor board (bypass, magnetometer detection), and simulated register bytes
fed through TIM2 interrupts give the host pipeline's attitude bit for bit
(the data-sheet calibration of a blank page; tests/test_device_e2e.py does
it with an uploaded one)."""
import os
import re
import subprocess

import numpy as np
import pytest

import stm32_board as sb
from conftest import need

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLE = os.path.join(ROOT, "examples", "stm32f103")
DOUBLE = re.compile(r"^(__aeabi_d\w+|__aeabi_[fil]2d|__(add|sub|mul|div)df3|__extendsfdf2|"
                    r"__truncdfsf2|(sin|cos|tan|asin|acos|atan|atan2|sqrt|pow|exp|log|fabs)$)")
# the default part's flash a user's application keeps: half of the C8's 64 KB
MAX_DEFAULT_FLASH = 32 * 1024


def _tools():
    for t in ("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-objcopy", "make"):
        need(t)

def build(out, part="c8", extra="", variables=()):
    _tools()
    try:
        return sb.build(EXAMPLE, out, part, extra, variables)
    except RuntimeError as exc:
        pytest.fail(str(exc))


def _unicorn():
    try:
        import unicorn  # noqa: F401
    except ImportError:
        need("unicorn (extra 'firmware')", False)


def section_sizes(elf):
    size = subprocess.run([need("arm-none-eabi-size"), "-A", elf], capture_output=True,
                          text=True, check=True).stdout
    return {ln.split()[0]: (int(ln.split()[1]), int(ln.split()[2]))
            for ln in size.splitlines() if ln.startswith(".") and len(ln.split()) == 3}


def section(elf, name):
    out = elf + name.replace(".", "_") + ".bin"
    subprocess.run([need("arm-none-eabi-objcopy"), "-O", "binary", "-j", name, elf, out],
                   check=True)
    with open(out, "rb") as fh:
        return fh.read()


@pytest.fixture(scope="module")
def images(tmp_path_factory):
    """The example as shipped for each part (PF_FIXED=1, pf_config.h's
    default for the core)."""
    base = tmp_path_factory.mktemp("stm32")
    return {p: build(str(base / p), p) for p in sb.PARTS}


@pytest.fixture(scope="module")
def elf(images):
    return images["c8"][0]


@pytest.fixture(scope="module")
def elf_float(tmp_path_factory):
    """The default part with the float code forced (-DPF_FIXED=0)."""
    return build(str(tmp_path_factory.mktemp("stm32_float")), "c8", "-DPF_FIXED=0")[0]


# the integer entry points the PF_FIXED=1 dispatch calls (robust mode)
FX_ENTRY = ("pf_robust_fx_update", "pf_euler_fx_from_quat", "pf_euler_fx_heading")


def test_fixed_point_by_default(elf, elf_float):
    """The shipped build links the integer paths (the float ones stay for
    the first samples and out-of-envelope input); -DPF_FIXED=0 links none."""
    fixed, flt = sb.symbols(elf), sb.symbols(elf_float)
    assert all(s in fixed for s in FX_ENTRY), [s for s in FX_ENTRY if s not in fixed]
    assert "pf_robust_update" in fixed          # the float fallback stays linked
    assert not [s for s in flt if "_fx_" in s or s.startswith("pf_fx")]


@pytest.mark.parametrize("part", sorted(sb.PARTS))
def test_memory_map_matches_the_part(images, part):
    """Vector table at the boot address, initial SP at the top of the part's
    SRAM, code and initialised data below the calibration page (the part's
    last flash page), static data plus the 4 KB stack reserve within the
    SRAM, no undefined symbol."""
    path, stdout = images[part]
    spec = sb.PARTS[part]
    syms = sb.symbols(path)
    assert not [s for s, (_, t) in syms.items() if t == "U"], "undefined symbols"
    addr = {k: v[0] for k, v in syms.items()}
    vec = np.frombuffer(section(path, ".isr_vector"), dtype="<u4")
    assert addr["g_vectors"] == sb.FLASH0 and vec.size == 16 + 60
    assert vec[0] == sb.RAM0 + spec["ram"] == addr["_estack"]
    assert vec[1] == addr["Reset_Handler"] | 1
    assert vec[3] == addr["HardFault_Handler"] | 1
    assert vec[16 + 28] == addr["TIM2_IRQHandler"] | 1         # TIM2 = IRQ 28
    assert vec[16 + 37] == addr["USART1_IRQHandler"] | 1       # USART1 = IRQ 37
    default = addr["Default_Handler"] | 1
    assert all(v == default for i, v in enumerate(vec[16:]) if i not in (28, 37))
    cal_page = sb.FLASH0 + spec["flash"] - 2 * spec["page"]     # the last two pages
    assert addr["_cal_page"] == cal_page and addr["_cal_page_size"] == spec["page"]
    sec = section_sizes(path)
    flash_end = max(a + n for s, (n, a) in sec.items() if s in (".isr_vector", ".text",
                                                                  ".ARM.exidx"))
    flash = sum(sec[s][0] for s in (".isr_vector", ".text", ".ARM.exidx", ".data") if s in sec)
    assert flash_end + sec[".data"][0] <= cal_page
    ram = sum(sec[s][0] for s in (".data", ".bss") if s in sec)
    assert sb.RAM0 <= sec[".bss"][1] and addr["_ebss"] + 0x1000 <= sb.RAM0 + spec["ram"]
    assert addr["_ebss"] - sb.RAM0 == ram
    print(f"\nSTM32F103{part.upper()}: flash {flash} B of {spec['flash'] // 1024} KB, "
          f"static RAM {ram} B + 4096 B stack reserve of {spec['ram'] // 1024} KB\n"
          + "\n".join(stdout.strip().splitlines()[-2:]))


def test_default_image_leaves_half_the_c8(images):
    sec = section_sizes(images["c8"][0])
    flash = sum(sec[s][0] for s in (".isr_vector", ".text", ".ARM.exidx", ".data") if s in sec)
    assert flash <= MAX_DEFAULT_FLASH, f"{flash} B of flash, more than {MAX_DEFAULT_FLASH}"


@pytest.mark.parametrize("image", ["elf", "elf_float"])
def test_no_double_precision(request, image):
    syms = sb.symbols(request.getfixturevalue(image))
    assert not [s for s in syms if DOUBLE.match(s)]


def test_builds_with_a_compiled_in_calibration(tmp_path):
    """upload --c-header writes a calibration the example compiles in; with
    a blank page the board uses it (and reports it as built in)."""
    from pyfusion import calfile, cli_upload, link
    cal = calfile.Calibration({"mag_chip": "hmc5883l", "gyro_fs": 1, "accel_fs": 2,
                               "mag_range": 1},
                              {"gyro": {"b": [12.0, -3.0, 0.5], "M": np.eye(3) * 2.66e-4}})
    cal_path = tmp_path / "cal.json"
    cal.save(cal_path)
    hdr = tmp_path / "my_cal.h"
    assert cli_upload.main(["--c-header", str(hdr), str(cal_path)]) == 0
    path, _ = build(str(tmp_path / "b"), "c8", f'-DPF_EXAMPLE_CALIB_HEADER=\\"{hdr}\\"')
    _unicorn()
    board = sb.Board(path, "c8", mag="hmc5883l", aux=True)
    board.boot()
    dec = link.Decoder()
    (info,) = [link.parse_info(f.payload) for f in dec.feed(board.drain())]
    assert info.cal_source == "builtin"
    out = board.receive(link.encode(link.CMD_CAL_READ, 1))
    (f,) = [f for f in dec.feed(out) if f.type == link.MSG_CAL]
    assert link.parse_cal(f.payload)[2] == cal.to_record()
    # for another magnetometer it does not apply: data-sheet scales
    board = sb.Board(path, "c8", mag="qmc5883l", aux=True)
    board.boot()
    (info,) = [link.parse_info(f.payload) for f in link.Decoder().feed(board.drain())]
    assert info.cal_source == "default" and info.mag_chip == "qmc5883l"


# ---- the image on the modelled board -------------------------------------------------

SENSOR_BOARDS = {
    "gy86": dict(mag="hmc5883l", aux=True),       # MPU6050 + HMC5883L (+ MS5611)
    "gy87_qmc": dict(mag="qmc5883l", aux=True),   # newer GY-87: QMC5883L behind the MPU6050
    "gy271": dict(mag="qmc5883l", aux=False),     # GY-521 + GY-271 (QMC5883L)
    "gy273": dict(mag="hmc5883l", aux=False),     # GY-521 + GY-273 (HMC5883L)
    "gy521": dict(mag=None, aux=False),           # MPU6050 alone: 6 axes
}


@pytest.mark.parametrize("kind", sorted(SENSOR_BOARDS))
def test_start_up_finds_the_magnetometer(elf, kind):
    """Start-up writes: MPU6050 woken, ranges and rate set, its I2C master
    off and the bypass on before any magnetometer is addressed; then the
    chip that answers is configured and reported."""
    _unicorn()
    from pyfusion import link
    cfg = SENSOR_BOARDS[kind]
    board = sb.Board(elf, "c8", **cfg)
    board.boot()
    log = board.i2c.log
    w = {(d, r): v for d, _, r, v in log}
    assert w[(0x68, 0x6B)] == 0x01 and w[(0x68, 0x1A)] == 3 and w[(0x68, 0x19)] == 4
    assert w[(0x68, 0x1B)] == 1 << 3 and w[(0x68, 0x1C)] == 2 << 3   # +-500 deg/s, +-8 g
    assert w[(0x68, 0x6A)] & 0x20 == 0 and w[(0x68, 0x37)] & 0x02
    first_mag = min((i for i, e in enumerate(log) if e[0] != 0x68), default=len(log))
    bypass_at = max(i for i, e in enumerate(log) if e[:3] == (0x68, "w", 0x37))
    assert bypass_at < first_mag
    # the MPU6050 reset (PWR_MGMT_1 = 0x80) is the first write, and the
    # firmware waits 100 ms after it before the next one (the data sheet's
    # start-up time); the QMC5883L's soft reset is followed by a wait too
    assert log[0] == (0x68, "w", 0x6B, 0x80) and board.delays_ms[0] == (100, 1)
    _, _, st = board.attitude()
    (info,) = [link.parse_info(f.payload) for f in link.Decoder().feed(board.drain())]
    assert info.mag_chip == (cfg["mag"] or "none") and st["mag_chip"] == \
        {None: 0, "hmc5883l": 1, "qmc5883l": 2}[cfg["mag"]]
    assert st["init_status"] == (0 if cfg["mag"] else -2) == info.init_status
    if cfg["mag"] == "hmc5883l":
        assert w[(0x1E, 0x00)] == 6 << 2 and w[(0x1E, 0x01)] == 1 << 5 and w[(0x1E, 0x02)] == 0
    elif cfg["mag"] == "qmc5883l":
        assert board.mag.resets == 1                         # soft reset first
        reset_at = [i for i, e in enumerate(log) if e[:3] == (0x0D, "w", 0x0A)][0]
        assert (10, reset_at + 1) in board.delays_ms
        assert w[(0x0D, 0x0B)] == 0x01                       # SET/RESET period
        assert w[(0x0D, 0x09)] == 0b00_00_10_01              # OSR 512, 2 G, 100 Hz, continuous
    assert info.gyro_fs == 1 and info.accel_fs == 2 and info.rate_hz == 200
    assert info.fixed and info.robust and info.cal_source == "default"


def test_without_a_magnetometer_the_board_runs_the_6_axis_filter(elf):
    """An MPU6050 alone (GY-521; "magnetometer none"): every step is a
    6-axis update, bit for bit the host's 6-axis pipeline on the counts the
    board sent (the data-sheet calibration, the same PF_FIXED build)."""
    _unicorn()
    from pyfusion import calfile, cli_fuse, link, sim
    board = sb.Board(elf, "c8", mag=None, aux=False)
    board.boot()
    dec = link.Decoder()
    (info,) = [link.parse_info(f.payload) for f in dec.feed(board.drain())]
    assert info.mag_chip == "none"
    dec.feed(board.receive(link.encode(link.CMD_STREAM, 1, link.stream_command(True, True))))
    tr = sim.concat(sim.static(0.2, 200.0), sim.rotation(0.5, 200.0, 90.0))
    rec = sim.simulate(tr, seed=6)
    raws, atts = [], []
    for k in range(tr.n):
        for f in dec.feed(board.tick(rec.imu_bytes[k])):
            if f.type == link.MSG_RAW:
                raws.append(link.parse_raw(f.payload))
            elif f.type == link.MSG_ATTITUDE:
                atts.append(link.parse_attitude(f.payload))
    assert len(raws) == len(atts) == tr.n and not any(r.mag_usable for r in raws)
    cols = {"t_us": np.array([r.t_us for r in raws], float)}
    for i, c in enumerate("xyz"):
        cols["g" + c] = np.array([r.gyr[i] for r in raws], float)
        cols["a" + c] = np.array([r.acc[i] for r in raws], float)
    cal = calfile.Calibration({"mag_chip": "none", "gyro_fs": 1, "accel_fs": 2,
                               "mag_range": 0}, {})
    _, q, st = cli_fuse.fuse(cols, rate=200.0, time_col="t_us", time_unit="us",
                             use_mag=False, calibration=cal, fixed=True)
    q_board = np.array([a.q for a in atts], np.float32)
    assert np.array_equal(q.astype(np.float32).view(np.uint32), q_board.view(np.uint32))
    assert np.array_equal(st, [a.status for a in atts])
    counters = board.attitude()[2]
    assert counters["steps"] == tr.n and counters["mag_steps"] == 0


def test_aux_magnetometer_needs_the_bypass():
    """The model's part of the claim above: behind the MPU6050 the
    magnetometer does not answer until the bypass is on."""
    mpu = sb.Mpu6050()
    bus = sb.I2C1(mpu, sb.Hmc5883l(), aux=True)
    assert bus.device(0x1E) is None
    mpu.write(0x37, 0x02)
    assert bus.device(0x1E) is not None
    mpu.write(0x6A, 0x20)                                    # its own master on again
    assert bus.device(0x1E) is None


# Executed instructions of one TIM2 step (Unicorn count, IT-skipped not
# included), with / without a new magnetometer sample, the raw and the
# attitude frames sent: I2C register handling, parsing, calibration,
# filter, Euler angles, heading, two frames with their CRC. Budgets: the
# counts measured (printed with pytest -s) plus about 10 %.
STEP_BUDGET = {"fixed": (9_440, 8_060), "float": (18_700, 16_150)}


def _functions(elf_path):
    fn = sorted((a & ~1, n) for n, (a, t) in sb.symbols(elf_path).items()
                if a is not None and t in "tTW")
    return [a for a, _ in fn], [n for _, n in fn]


@pytest.mark.parametrize("variant,chip", [("fixed", "hmc5883l"), ("fixed", "qmc5883l"),
                                          ("float", "hmc5883l")])
def test_example_runs_the_pipeline_bit_exactly(request, variant, chip):
    """Simulated register bytes through TIM2 interrupts: the attitude the
    board sends and the Euler angles and heading it publishes equal, bit for
    bit, the host pipeline (data-sheet calibration through
    pf_calib_affine_apply, the filter of the same PF_FIXED build, the same
    mode) on the counts it sent. Overflowed magnetometer samples and a
    saturated gyro axis are counted by the firmware and handled alike. The
    shipped image's steps run the integer update and Euler code."""
    _unicorn()
    import bisect

    import unicorn

    from pyfusion import _fusion, _fusion_fx, calfile, cli_fuse, link, sensors, sim
    path = request.getfixturevalue("elf" if variant == "fixed" else "elf_float")
    board = sb.Board(path, "c8", mag=chip, aux=True)
    board.boot()
    dec = link.Decoder()
    dec.feed(board.drain())
    dec.feed(board.receive(link.encode(link.CMD_STREAM, 1, link.stream_command(True, True))))
    tr = sim.concat(sim.static(0.2, 200.0), sim.rotation(0.8, 200.0, 90.0))
    magcfg = sim.Qmc5883lConfig() if chip == "qmc5883l" else sim.Hmc5883lConfig()
    rec = sim.simulate(tr, mag=magcfg, seed=5)
    new_idx = np.flatnonzero(rec.mag_new)
    status = rec.mag_status.copy()
    if chip == "hmc5883l":   # two samples overflow (-4096 on X, then on Y)
        rec.mag_bytes[new_idx[10], 0:2] = (0xF0, 0x00)
        rec.mag_bytes[new_idx[20], 4:6] = (0xF0, 0x00)
    else:                    # OVL set on two samples
        status[new_idx[10]] |= 0x02
        status[new_idx[20]] |= 0x02
    rec.imu_bytes[120, 10:12] = (0x7F, 0xFF)   # a gyro axis at the +32767 rail
    raws, atts, eul = [], [], []
    for k in range(tr.n):
        for f in dec.feed(board.tick(rec.imu_bytes[k], rec.mag_bytes[k], int(status[k]))):
            if f.type == link.MSG_RAW:
                raws.append(link.parse_raw(f.payload))
            elif f.type == link.MSG_ATTITUDE:
                atts.append(link.parse_attitude(f.payload))
        eul.append(board.attitude()[1])
    assert len(raws) == len(atts) == tr.n and dec.lost == 0 and dec.crc_errors == 0
    # the counts it sent are those of the register bytes
    np.testing.assert_array_equal([r.acc + (r.temp,) + r.gyr for r in raws],
                                  sensors.mpu6050_parse(rec.imu_bytes).raw)
    cols = {"t_us": np.array([r.t_us for r in raws], float)}
    for i, c in enumerate("xyz"):
        cols["g" + c] = np.array([r.gyr[i] for r in raws], float)
        cols["a" + c] = np.array([r.acc[i] for r in raws], float)
        cols["m" + c] = np.array([r.mag[i] if r.mag_usable else np.nan for r in raws], float)
    cal = calfile.Calibration({"mag_chip": chip, "gyro_fs": 1, "accel_fs": 2,
                               "mag_range": 1 if chip == "hmc5883l" else 0}, {})
    _, q, st = cli_fuse.fuse(cols, rate=200.0, time_col="t_us", time_unit="us",
                             calibration=cal, fixed=variant == "fixed")
    q_board = np.array([a.q for a in atts], np.float32)
    assert np.array_equal(q.astype(np.float32).view(np.uint32), q_board.view(np.uint32))
    assert np.array_equal(st, [a.status for a in atts])
    core = _fusion_fx if variant == "fixed" else _fusion
    q32 = np.ascontiguousarray(q, np.float32)
    euler = np.empty((tr.n, 3), np.float32)
    heading = np.empty(tr.n, np.float32)
    core.euler_from_quat(q32, euler)
    core.euler_heading(q32, heading)
    eul = np.array(eul, np.float32)
    assert np.array_equal(eul[:, :3].view(np.uint32), euler.view(np.uint32))
    assert np.array_equal(eul[:, 3].view(np.uint32), heading.view(np.uint32))
    counters = board.attitude()[2]
    assert counters["i2c_errors"] == 0 and counters["saturated"] == 1
    assert counters["mag_rejected"] == 2
    assert counters["steps"] == tr.n and counters["mag_steps"] == int(
        np.isfinite(cols["mx"]).sum())
    assert sum(1 for r in raws if r.flags & link.RAW_MAG_OVERFLOW) == 2

    # executed instructions of one interrupt (bus flags always ready, so this
    # is the CPU work). Unicorn skips instructions of failed IT conditions,
    # so these are lower bounds; the budgets are upper bounds.
    addrs, names = _functions(path)
    count = [0]
    prof = {}

    def tick(uc, address, size, data):
        count[0] += 1
        name = names[bisect.bisect_right(addrs, address) - 1]
        prof[name] = prof.get(name, 0) + 1
    cost, ran = {}, {}
    for new in (True, False):
        h = board.uc.hook_add(unicorn.UC_HOOK_CODE, tick)
        board.uc.ctl_flush_tb()  # cached blocks were translated without the hook
        count[0] = 0
        prof.clear()
        if chip == "hmc5883l":
            board.mag.set_sample(rec.mag_bytes[-1], new)
        else:
            board.mag.set_sample(rec.mag_bytes[-1], 1 if new else 0)
        board.mpu.regs[0x3B:0x3B + 14] = bytes(rec.imu_bytes[-1])
        board.irq("TIM2_IRQHandler")
        board.uc.hook_del(h)
        board.drain()
        cost[new], ran[new] = count[0], dict(prof)
    print(f"\nTIM2 step ({variant}, {chip}): {cost[True]} instructions with a new magnetometer "
          f"sample, {cost[False]} without (Unicorn count, IT-skipped not included)")
    float_path = {"pf_fusion_gyro_step", "pf_accmag_scaled", "pf_fusion_interp",
                  "pf_atan2f", "pf_paper_update", "pf_robust_update"}
    if variant == "fixed":
        assert "pf_robust_fx_update" in ran[True] and "pf_euler_fx_from_quat" in ran[True]
        for new in (True, False):
            assert not float_path & set(ran[new]), (new, sorted(float_path & set(ran[new])))
    else:
        assert not [f for f in ran[True] if "_fx_" in f or f.startswith("pf_fx")]
        assert "pf_atan2f" in ran[True]
    assert cost[True] <= STEP_BUDGET[variant][0] and cost[False] <= STEP_BUDGET[variant][1]
    assert board.stack_used() <= 0x1000


def _readme_sizes():
    """README's example-size block, skipping the test when it was written
    for another compiler version than this one."""
    with open(os.path.join(ROOT, "README.md")) as fh:
        text = fh.read()
    block = text[text.index("<!-- example-sizes -->"):text.index("<!-- /example-sizes -->")]
    version = subprocess.run([need("arm-none-eabi-gcc"), "--version"],
                             capture_output=True, text=True, check=True).stdout.splitlines()[0]
    if version not in block:
        pytest.skip(f"README's sizes are for another compiler than {version}")
    return block


def test_readme_sizes_are_the_builds(images):
    """README's size table (written by bench/example_size.py from the build)
    holds what this compiler builds, for each part as shipped; with another
    compiler version the figures may differ and the check is skipped."""
    block = _readme_sizes()
    for part, (path, _) in images.items():
        sec = section_sizes(path)
        flash = sum(sec[s][0] for s in (".isr_vector", ".text", ".ARM.exidx", ".data") if s in sec)
        ram = sec[".data"][0] + sec[".bss"][0]
        row = [ln for ln in block.splitlines() if f"(`{part}`) | as shipped" in ln]
        assert len(row) == 1, part
        assert f"| {flash:,} B of" in row[0] and f"| {ram:,} B of" in row[0], (part, row[0])


@pytest.fixture(scope="module")
def elf_paper(tmp_path_factory):
    """The default part with the paper mode compiled in too (PAPER=1)."""
    return build(str(tmp_path_factory.mktemp("stm32_paper")), "c8", "", ("PAPER=1",))[0]


def _readme_row(build_name):
    block = _readme_sizes()
    rows = [ln for ln in block.splitlines() if f"(`c8`) | {build_name}" in ln]
    assert len(rows) == 1, build_name
    return rows[0]


def test_readme_sizes_of_the_other_builds(elf_float, elf_paper):
    """The README's rows for the float filter (EXTRA_CFLAGS=-DPF_FIXED=0)
    and for PAPER=1 hold what this compiler builds, as the shipped rows do."""
    for path, name in ((elf_float, "float filter"), (elf_paper, "paper mode compiled in too")):
        sec = section_sizes(path)
        flash = sum(sec[s][0] for s in (".isr_vector", ".text", ".ARM.exidx", ".data") if s in sec)
        ram = sec[".data"][0] + sec[".bss"][0]
        row = _readme_row(name)
        assert f"| {flash:,} B of" in row and f"| {ram:,} B of" in row, (name, row)


def test_paper_code_is_left_out_of_the_shipped_image(elf, elf_paper):
    """As shipped (-DPF_FUSION_PAPER=0, --gc-sections) the image holds no
    function of the paper mode's files; PAPER=1 links them."""
    paper = ("pf_paper_update", "pf_paper_update_imu", "pf_paper_fx_update", "pf_paper_init")
    shipped, with_paper = sb.symbols(elf), sb.symbols(elf_paper)
    assert not [s for s in shipped if s.startswith("pf_paper_")], \
        sorted(s for s in shipped if s.startswith("pf_paper_"))
    assert all(s in with_paper for s in paper), [s for s in paper if s not in with_paper]
