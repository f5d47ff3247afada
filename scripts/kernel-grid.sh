#!/usr/bin/env bash
# The kernel x dataset picture grid of README's "Choosing a kernel": `btvol render` of
# each real volume (and Marschner-Lobb) with each interpolating or smoothing kernel at
# the default fit and shading, assembled with ImageMagick's montage.
#   bash scripts/kernel-grid.sh [OUT.png]   (default docs/images/kernel-grid.png)
# Needs the btvol binary (cargo build --release, or BTVOL=path) and the Debian data
# packages of scripts/install-deps.sh (invesalius-examples, mricron-data, dxsamples).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-docs/images/kernel-grid.png}"
btvol="${BTVOL:-target/release/btvol}"
[ -x "$btvol" ] || btvol=target/debug/btvol
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
# name | input | iso | view | zoom
datasets=(
  "CT 300|/usr/share/doc/invesalius-examples/examples/Cranium.inv3|300|-1,-0.6,-0.2|1.6"
  "MRI 60|/usr/share/mricron/templates/ch2.nii.gz|60|0,-1,-0.3|1.4"
  "water 0.3|/usr/share/dx/samples/data/watermolecule.dx|0.3|-1,-0.8,-0.6|1.3"
  "ML 41^3, 0.5|--synthetic ml:41|0.5|-1,-0.8,-0.6|1.3"
)
kernels=(prefiltered-bspline catmull-rom cubic-bspline tent)
tiles=()
for d in "${datasets[@]}"; do
  IFS='|' read -r label input iso view zoom <<<"$d"
  for k in "${kernels[@]}"; do
    png="$tmp/$(echo "$label-$k" | tr -c 'a-zA-Z0-9-' _).png"
    # shellcheck disable=SC2086 # "--synthetic ml:41" is two words on purpose
    "$btvol" render $input --iso "$iso" --kernel "$k" --view="$view" --zoom "$zoom" \
      --size 320x240 --supersample 2 -o "$png" >/dev/null
    tiles+=(-label "$label, $k" "$png")
  done
done
montage "${tiles[@]}" -tile "${#kernels[@]}x" -geometry +4+4 -background '#1c1f24' \
  -fill white -font DejaVu-Sans -pointsize 14 "$out"
echo "wrote $out (${#datasets[@]} datasets x ${#kernels[@]} kernels)"
