#!/usr/bin/env bash
# Builds the libFuzzer harness tests/fuzz/fuzz_pf.c over every csrc/*.c with
# AddressSanitizer and UndefinedBehaviorSanitizer (any report aborts), using
# the project's numerics flags (csrc/numerics.flags) so the fuzzed code
# computes what the firmware computes.
#   tests/fuzz/build.sh [OUT]            default OUT: build/fuzz/fuzz_pf
#   EXTRA_CFLAGS="-DPF_FUZZ_CANARY" ...  extra flags (the canary build of the tests)
#   COVERAGE=1 ...                       add source-based coverage instrumentation
# Run:  OUT -max_total_time=60 SCRATCH_DIR tests/fuzz/corpus
# Replay one reproducer:  OUT crash-<sha1>
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
out="${1:-$root/build/fuzz/fuzz_pf}"
cc="${CC_FUZZ:-clang}"
mkdir -p "$(dirname "$out")"
cov=()
if [ "${COVERAGE:-0}" = 1 ]; then
    cov=(-fprofile-instr-generate -fcoverage-mapping)
fi
# shellcheck disable=SC2046
"$cc" -g -O1 -fno-omit-frame-pointer \
    -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
    $(cat "$root/csrc/numerics.flags") -Wall -Wextra -Werror \
    "${cov[@]}" ${EXTRA_CFLAGS:-} \
    -I "$root/csrc" "$root"/csrc/*.c "$here/fuzz_pf.c" -lm -o "$out"
