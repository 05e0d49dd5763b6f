#!/usr/bin/env bash
# The long robustness runs of issue 6 (not part of scripts/test.sh):
#   1. the C-ABI fuzzer for an hour (FUZZ_HOURS, default 1; seed FUZZ_SEED);
#   2. the 10-hour run: 1e6 doSteps of 0.036 s of steady towing at 80 segments, no drift
#      after the relaxation to the scheme's discrete equilibrium (TOWED_LONG_STEPS to change);
#   3. valgrind memcheck of tests/fmi_abi.rs and of 5000 fuzz sequences (scripts/valgrind.sh).
# Each prints its counts; the script stops at the first failure.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=$(python3 -c "print(int(float('${FUZZ_HOURS:-1}') * 3600))")
echo "== 1. fuzz for $secs s"
FUZZ_SECONDS="$secs" FUZZ_SEED="${FUZZ_SEED:-12345}" \
    cargo test --release --test fuzz_abi -- --nocapture 2>&1 | grep -E "^fuzz|^calls|test result|panicked|HANG"
echo "== 2. 10-hour run (1e6 doSteps, 80 segments)"
TOWED_LONG_STEPS="${TOWED_LONG_STEPS:-1000000}" TOWED_LONG_SEGMENTS=80 \
    cargo test --release --test robustness long_steady_run_does_not_drift -- --nocapture 2>&1 | grep -E "^long|test result|panicked"
echo "== 3. valgrind"
scripts/valgrind.sh 5000
