# pyfusion: the two commands of the README do all set-up on a fresh clone.
#   make demo   - run the main job (simulated experiments through the C filter)
#   make test   - install what is missing, build, run every test
# Other targets: build, bench, firmware, docs, clean.

PY      ?= python3
VENV    := .venv
VPY     := $(VENV)/bin/python
STAMP   := $(VENV)/.stamp-deps
# Extras the tests need (scipy/hypothesis for references, unicorn & co for the
# emulated Cortex-M3, pyserial and matplotlib for the device tools' end-to-end
# test); bench adds the peer libraries measured against.
EXTRAS  ?= test,firmware,device,plot,docs

.PHONY: demo test build bench firmware docs sysdeps deps clean

$(VPY):
	$(PY) -m venv $(VENV)

$(STAMP): pyproject.toml setup.py | $(VPY)
	$(VPY) -m pip install -q --disable-pip-version-check -U pip "setuptools>=77" wheel "cython>=3" "numpy>=2"
	$(VPY) -m pip install -q --disable-pip-version-check --no-build-isolation -e ".[$(EXTRAS)]"
	touch $@

deps: $(STAMP)

# System packages (cross compiler, newlib, QEMU): installed with apt when
# missing and we are root; otherwise the firmware tests skip (and fail in CI).
sysdeps:
	@bash .ci/sysdeps.sh

# Rebuild the extension in place when csrc/ or pyx/ changed. flock serialises
# concurrent builds in one tree.
build: deps
	@flock .build.lock $(VPY) setup.py -q build_ext --inplace >/dev/null

# The suite on both cores of CI's machine (pytest-xdist): whole test files
# per worker, so a file's module-scoped builds are made once, in the order
# tests/conftest.py gives (the longest files first). TEST_WORKERS=0 runs it
# in one process.
TEST_WORKERS ?= 2
test: sysdeps build
	$(VPY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder tests

# The demo's figures need matplotlib (the plot extra); without it the demo
# still prints its table.
demo: build
	@$(VPY) -c "import matplotlib" 2>/dev/null || $(VPY) -m pip install -q --disable-pip-version-check "matplotlib>=3.5"
	$(VPY) -m pyfusion demo

bench: sysdeps
	$(MAKE) build EXTRAS=test,firmware,device,bench,plot STAMP=$(VENV)/.stamp-bench
	$(VPY) -m pip install -q --disable-pip-version-check ".[bench]" --no-build-isolation --no-deps >/dev/null 2>&1 || true
	$(VPY) -m pip install -q --disable-pip-version-check vqf imufusion ahrs
	$(VPY) bench/host_speed.py
	$(VPY) bench/csv_speed.py
	$(VPY) bench/wheel_size.py
	$(MAKE) firmware
	$(MAKE) -C bench/cortex_m3 cores
	$(VPY) bench/cortex_m3/m3bench.py --no-build
	$(VPY) bench/example_size.py
	$(VPY) bench/accuracy.py --require-peers
	$(VPY) bench/latency.py

# Bare-metal STM32F103ZET6 images of csrc/ (-O2 and -Os, map files) and their
# QEMU mps2-an385 links, in bench/cortex_m3/build/.
firmware: sysdeps
	$(MAKE) -C bench/cortex_m3

# The API reference from the numpydoc docstrings (docs/api/ -> docs/_build/html):
# installs the docs extra of pyproject.toml (Sphinx, numpydoc) into .venv,
# which make test does not need.
DOCS_REQS = $(VPY) -c "import re; t = open('pyproject.toml').read(); \
	print(' '.join(re.findall(r'\"([^\"]+)\"', re.search(r'^docs = \[(.*)\]', t, re.M).group(1))))"
docs: build
	@$(VPY) -m pip install -q --disable-pip-version-check $$($(DOCS_REQS))
	$(VPY) -m sphinx -q -W -E -b html docs/api docs/_build/html
	@echo "docs/_build/html/index.html"

clean:
	rm -rf build pyfusion/*.so pyx/*.c .build.lock docs/_build
