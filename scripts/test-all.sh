#!/usr/bin/env bash
# Runs every btvol test: formatting, clippy, the header check, cargo tests, then the
# CMake build (C/C++ API tests, vtkBTIsosurface, btvol_demo) and ctest under a private Xvfb.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"; chmod 700 "$XDG_RUNTIME_DIR"
cargo fmt --all -- --check
cargo clippy --all-targets --features viewer --quiet -- -D warnings
# GPU tests must run in CI (Mesa lavapipe is installed above); no adapter is a failure.
export BTVOL_REQUIRE_GPU=1
# --features viewer adds the viewer (src/viewer/, btvol-view) and tests/viewer.rs, which
# starts its own Xvfb and drives the window with xdotool.
cargo test --features viewer --quiet
# The release cdylib shares cargo's target dir (CARGO_TARGET_DIR or ./target).
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release \
  -DBTVOL_CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
cmake --build build -j "$(nproc)"
bash scripts/with-xvfb.sh ctest --test-dir build --output-on-failure
