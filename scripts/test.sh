#!/usr/bin/env bash
# Runs every test: the house rules first (rustfmt, clippy), then the Rust unit and
# integration tests (physics and the C ABI in-process), then the Python tests that drive the
# built fmu/TowedSystem.fmu as a user would.
# Installs what it needs: rustfmt and clippy (rustup) when missing, Rust crates via cargo,
# the portable FMU toolchain (build.rs: ziglang and cargo-zigbuild in
# target/portable-toolchain/), valgrind (Debian) for the memcheck run, a Python virtual
# environment in .venv/ (reused when present), and Debian's libtbb12 for ecospy.
set -euo pipefail
cd "$(dirname "$0")/.."

for tool in fmt clippy; do
  if ! cargo "$tool" --version >/dev/null 2>&1; then
    echo "== installing the Rust component for cargo $tool"
    component=$([ "$tool" = fmt ] && echo rustfmt || echo clippy)
    rustup component add "$component" || { echo "cargo $tool is missing: run \`rustup component add $component\`" >&2; exit 1; }
  fi
done

echo "== cargo fmt --check"
cargo fmt --check

echo "== cargo clippy --release --all-targets -- -D warnings (no nested FMU build: TOWED_SYSTEM_SKIP_FMU)"
TOWED_SYSTEM_SKIP_FMU=1 cargo clippy --release --all-targets -- -D warnings

echo "== cargo build --release (also packages fmu/TowedSystem.fmu, the portable binary)"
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
