#!/usr/bin/env bash
# The README's main command: installs what is missing, builds the library, the C/C++
# tests, vtkBTIsosurface and btvol_demo with CMake in build/, runs the demo on the
# embedded default (C60 "bucky" 64^3) under a private Xvfb and prints where the
# side-by-side PNG is. Extra arguments go to btvol_demo (e.g. a volume file, --iso 80).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"; chmod 700 "$XDG_RUNTIME_DIR"
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release \
  -DBTVOL_CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}" >/dev/null
cmake --build build -j "$(nproc)"
out="$PWD/build/btvol_demo.png"
bash scripts/with-xvfb.sh build/cpp_demo/btvol_demo --output "$out" "$@"
echo
echo "side-by-side image (MC left, BT right): $out"
