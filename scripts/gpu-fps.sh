#!/usr/bin/env bash
# Frame rates of the GPU renderer next to the CPU renderer (1600x1200, 64^3 volumes,
# 1 and 3 iso levels, iso change). Run on a machine with a real GPU and its Vulkan
# driver; on a machine without one it measures Mesa's lavapipe (the CPU).
set -euo pipefail
cd "$(dirname "$0")/.."
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"; chmod 700 "$XDG_RUNTIME_DIR"
command -v vulkaninfo >/dev/null && vulkaninfo --summary 2>/dev/null | grep -E "deviceName|driverName" || true
cargo bench --bench gpu "$@"
