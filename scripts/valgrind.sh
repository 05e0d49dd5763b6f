#!/usr/bin/env bash
# Memcheck of the in-process C-ABI tests (tests/fmi_abi.rs) and a short fuzz run
# (tests/fuzz_abi.rs, FUZZ_SEQUENCES, default 300): fails on any memcheck error or any
# definitely-lost byte. Installs valgrind with apt-get when missing (root only).
# About 1 minute on 2 cores. Usage: scripts/valgrind.sh [FUZZ_SEQUENCES]
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v valgrind >/dev/null; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq valgrind >/dev/null
    else
        echo "valgrind is missing and cannot be installed (not root or no apt-get)" >&2
        exit 1
    fi
fi
seq="${1:-300}"
bins=$(cargo test --release --no-run --test fmi_abi --test fuzz_abi --message-format=json 2>/dev/null \
    | python3 -c 'import json,sys
for l in sys.stdin:
    m = json.loads(l)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] in ("fmi_abi", "fuzz_abi"):
        print(m["target"]["name"], m["executable"])')
log=$(mktemp)
trap 'rm -f "$log"' EXIT
echo "$bins" | while read -r name exe; do
    echo "== valgrind memcheck: $name"
    rc=0
    FUZZ_SEQUENCES="$seq" valgrind --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite \
        --show-leak-kinds=definite "$exe" --test-threads=2 --nocapture >"$log" 2>&1 || rc=$?
    grep -E "^fuzz|ERROR SUMMARY|definitely lost|test result" "$log" || true
    if [ "$rc" != 0 ]; then
        tail -50 "$log" >&2
        echo "valgrind: $name failed (exit $rc)" >&2
        exit 1
    fi
done
