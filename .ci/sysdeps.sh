#!/usr/bin/env bash
# Installs the Debian packages the firmware build and its tests need, when they
# are missing and we may (root). Idempotent and quiet when all is present.
set -eu
need=()
command -v arm-none-eabi-gcc >/dev/null 2>&1 || need+=(gcc-arm-none-eabi)
[ -e /usr/lib/arm-none-eabi/newlib/thumb/v7-m/nofp/libc_nano.a ] || need+=(libnewlib-arm-none-eabi)
command -v qemu-system-arm >/dev/null 2>&1 || need+=(qemu-system-arm)
# Hardening (tests/test_fuzz.py, test_sanitizers.py, test_static_analysis.py):
# clang with ASan/UBSan and libFuzzer (the runtimes are in libclang-rt-14-dev,
# only recommended by clang, so named here), cppcheck, clang-tidy.
command -v clang >/dev/null 2>&1 || need+=(clang)
# g++: pf.h included from C++ (tests/test_compile.py).
command -v g++ >/dev/null 2>&1 || need+=(g++)
compgen -G "/usr/lib/llvm-*/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a" >/dev/null \
    || need+=(libclang-rt-14-dev)
command -v cppcheck >/dev/null 2>&1 || need+=(cppcheck)
command -v clang-tidy >/dev/null 2>&1 || need+=(clang-tidy)
[ ${#need[@]} -eq 0 ] && exit 0
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "sysdeps: installing ${need[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >/dev/null
    apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
else
    echo "sysdeps: missing ${need[*]} (not root: firmware tests will skip)" >&2
fi
