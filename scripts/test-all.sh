#!/usr/bin/env bash
# Runs every btvol test: formatting, clippy, the header check, cargo tests, then the
# CMake build (C/C++ API tests, vtkBTIsosurface, btvol_demo) and ctest under a private Xvfb,
# then the C/C++ API tests under ASan + UBSan (build-sanitize/, ctest -L sanitize), then the
# Python module (python/, scripts/test-python.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
# A clean run needs about 4 GB (target dir, build dirs); say so up front, not as a linker
# crash at the end.
target_dir="${CARGO_TARGET_DIR:-$PWD/target}"
free_kb=$(df -Pk "$(dirname "$target_dir")" 2>/dev/null | awk 'NR == 2 {print $4}') || true
if [ -n "$free_kb" ] && [ "$free_kb" -lt $((5 * 1024 * 1024)) ]; then
  echo "test-all: warning: only $((free_kb / 1024)) MB free for $target_dir; a clean run needs about 4 GB" >&2
fi
# Incremental caches only help edit-compile loops; off, they save several GB of disk.
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"; chmod 700 "$XDG_RUNTIME_DIR"
cargo fmt --all -- --check
cargo clippy --all-targets --features viewer --quiet -- -D warnings
# GPU tests must run in CI (Mesa lavapipe is installed above); no adapter is a failure.
export BTVOL_REQUIRE_GPU=1
# --features viewer adds the viewer (src/viewer/, `btvol view`) and tests/viewer.rs, which
# starts its own Xvfb and drives the window with xdotool.
cargo test --features viewer --quiet
# The cdylib shares cargo's target dir (CARGO_TARGET_DIR or ./target).
# The `test` profile (opt-level 3, like release) reuses the dependencies cargo test built.
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DBTVOL_CARGO_PROFILE=test \
  -DBTVOL_CARGO_TARGET_DIR="$target_dir"
cmake --build build -j "$(nproc)"
bash scripts/with-xvfb.sh ctest --test-dir build --output-on-failure
# The C/C++ API tests again (hostile input, threads, C99 API, C++ wrapper) built with
# AddressSanitizer + UndefinedBehaviorSanitizer; the same cdylib, no VTK.
cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBTVOL_SANITIZE=ON -DBTVOL_CARGO_PROFILE=test \
  -DBTVOL_WITH_VTK=OFF -DBTVOL_WITH_PARAVIEW=OFF -DBTVOL_CARGO_TARGET_DIR="$target_dir"
cmake --build build-sanitize -j "$(nproc)"
ctest --test-dir build-sanitize -L sanitize --output-on-failure
# The Python module: built by maturin, tested with pytest against the command line.
bash scripts/test-python.sh
