#!/usr/bin/env bash
# Runs every test: the Rust unit and integration tests (physics and the C ABI in-process),
# then the Python tests that drive the built fmu/TowedSystem.fmu as a user would.
# Installs what it needs: Rust crates via cargo, valgrind (Debian) for the memcheck run, a
# Python virtual environment in .venv/ (reused when present), and Debian's libtbb12 for ecospy.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo build --release (also packages fmu/TowedSystem.fmu)"
cargo build --release

echo "== cargo test --release"
cargo test --release

echo "== valgrind memcheck of the C-ABI tests (installs valgrind when missing)"
./scripts/valgrind.sh

echo "== Python environment (.venv)"
req=tests/python/requirements.txt
stamp=.venv/.requirements.sha
want=$(sha256sum "$req" | cut -d' ' -f1)
if [ ! -x .venv/bin/python ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  python3 -m venv .venv
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -r "$req"
  echo "$want" > "$stamp"
fi
if ! ldconfig -p 2>/dev/null | grep -q 'libtbb.so.12'; then
  echo "== installing libtbb12 (needed by ecospy)"
  if [ "$(id -u)" = 0 ]; then
    (apt-get update -qq && apt-get install -y -qq libtbb12) || echo "warning: could not install libtbb12"
  else
    echo "warning: libtbb12 missing and not root; the ecos coupling test will fail"
  fi
fi

echo "== pytest"
.venv/bin/python -m pytest -q tests/python "$@"
