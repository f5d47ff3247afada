#!/usr/bin/env bash
# Builds the Python module btvol (python/: PyO3 + numpy, an abi3 wheel made by maturin)
# and runs its pytest suite (python/tests) with the system Python, whose numpy and
# python3-vtk9 come from Debian, against the btvol command line built by cargo.
#   bash scripts/test-python.sh [pytest args]
set -euo pipefail
cd "$(dirname "$0")/.."
root="$PWD"
py=/usr/bin/python3
[ -x "$py" ] || py=python3
venv="$root/target/python-venv"
# A venv that sees the system packages (numpy, vtk), with maturin and pytest from PyPI.
if [ ! -x "$venv/bin/python" ]; then
  "$py" -m venv --system-site-packages "$venv"
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check "maturin>=1.5,<2" "pytest>=7"
# pyvista for its round trip: 0.42, the last that takes Debian's VTK 9.1 (newer ones want
# a VTK >= 9.3 wheel), without its dependencies' VTK wheel.
"$venv/bin/python" -m pip install -q --disable-pip-version-check --no-deps "pyvista==0.42.3" \
  "scooby>=0.5" "pooch>=1.6" "platformdirs>=2.5"
export CARGO_TARGET_DIR="$root/target/python"
# The crate is its own workspace: format and lint it here (test-all covers the root one).
cargo fmt --manifest-path python/Cargo.toml -- --check
(cd python && cargo clippy --release --quiet -- -D warnings)
rm -rf "$root/target/wheels"
(cd python && "$venv/bin/maturin" build --release --quiet --out "$root/target/wheels")
"$venv/bin/python" -m pip install -q --disable-pip-version-check --force-reinstall --no-deps \
  "$root"/target/wheels/btvol-*.whl
# The command line the suite compares with (cargo's test profile builds it).
cli="$root/target/debug/btvol"
[ -x "$cli" ] || (cd "$root" && cargo build --profile test --bin btvol)
cd "$root/python/tests"  # not python/: the installed wheel, not the source folder
# Under a private Xvfb (or $DISPLAY): the example renders through VTK's X window.
BTVOL_CLI="$cli" bash "$root/scripts/with-xvfb.sh" "$venv/bin/python" -m pytest -q "$@" .
