"""Flash and RAM of the STM32F103 example for each part and build option,
from the build (make -C examples/stm32f103, arm-none-eabi-size). Writes the
table into README.md (between its example-sizes markers) and into
bench/results/stm32_example.md; `make bench` runs it.

    .venv/bin/python bench/example_size.py [--check]

--check compares instead of writing: exit 1 when the README's table is not
what this compiler builds (tests/test_stm32_example.py does the same).
"""
import argparse
import os
import re
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLE = os.path.join(ROOT, "examples", "stm32f103")
README = os.path.join(ROOT, "README.md")
RESULT = os.path.join(ROOT, "bench", "results", "stm32_example.md")
BEGIN, END = "<!-- example-sizes -->", "<!-- /example-sizes -->"

PARTS = {"c8": ("STM32F103C8 (blue pill)", 64, 20), "cb": ("STM32F103CB", 128, 20),
         "ze": ("STM32F103ZE", 512, 64)}
VARIANTS = [("c8", "", ""), ("cb", "", ""), ("ze", "", ""),
            ("c8", "-DPF_FIXED=0", "float filter (`EXTRA_CFLAGS=-DPF_FIXED=0`)"),
            ("c8", "PAPER=1", "paper mode compiled in too (`PAPER=1`)")]


def sizes(part, option, out):
    args = ["make", "-s", "-C", EXAMPLE, f"PART={part}", f"BUILD={out}"]
    if option.startswith("PAPER="):
        args.append(option)
    elif option:
        args.append(f"EXTRA_CFLAGS={option}")
    subprocess.run(args, check=True, capture_output=True, text=True)
    res = subprocess.run(["arm-none-eabi-size", "-A", os.path.join(out, "stm32_example.elf")],
                         check=True, capture_output=True, text=True).stdout
    sec = {ln.split()[0]: int(ln.split()[1]) for ln in res.splitlines()
           if ln.startswith(".") and len(ln.split()) == 3}
    flash = sum(sec.get(s, 0) for s in (".isr_vector", ".text", ".ARM.exidx", ".data"))
    ram = sec.get(".data", 0) + sec.get(".bss", 0)
    return flash, ram


def compiler():
    out = subprocess.run(["arm-none-eabi-gcc", "--version"], check=True, capture_output=True,
                         text=True).stdout
    return out.splitlines()[0]


def table():
    rows = ["| part (make PART=) | build | flash | static RAM (+ 4 KB stack reserve) |",
            "|---|---|---:|---:|"]
    with tempfile.TemporaryDirectory() as tmp:
        for k, (part, option, label) in enumerate(VARIANTS):
            flash, ram = sizes(part, option, os.path.join(tmp, str(k)))
            name, fkb, rkb = PARTS[part]
            rows.append(f"| {name} (`{part}`) | {label or 'as shipped'} | "
                        f"{flash:,} B of {fkb} KB | {ram:,} B of {rkb} KB |")
    return "\n".join(rows) + f"\n\n(`{compiler()}`, -Os; `make bench` regenerates this table.)"


def replace_block(text, block):
    pat = re.compile(re.escape(BEGIN) + ".*?" + re.escape(END), re.S)
    if not pat.search(text):
        raise SystemExit(f"README.md has no {BEGIN} ... {END} block")
    return pat.sub(BEGIN + "\n" + block + "\n" + END, text)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--check", action="store_true")
    args = p.parse_args(argv)
    block = table()
    with open(README) as fh:
        text = fh.read()
    new = replace_block(text, block)
    if args.check:
        if new != text:
            print("README.md's example sizes differ from the build:\n" + block)
            return 1
        return 0
    with open(README, "w") as fh:
        fh.write(new)
    with open(RESULT, "w") as fh:
        fh.write("# STM32F103 example: flash and RAM\n\nFrom `bench/example_size.py`.\n\n"
                 + block + "\n")
    print(block)
    return 0


if __name__ == "__main__":
    sys.exit(main())
