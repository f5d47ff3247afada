#!/usr/bin/env bash
# Regenerates README's surface deviation table: runs btvol_demo on each analytic field
# (sizes 41^3 and 64^3, the default kernel and Catmull-Rom) and prints one markdown row
# per case: mean / RMS / p95 / max closest-point distance in voxels, for MC, the BT
# surface and the exact kernel reconstruction, and BT/MC.
#   bash scripts/deviation-table.sh [build-dir]     (default build/, after cmake --build)
set -euo pipefail
demo="${1:-build}/cpp_demo/btvol_demo"
[ -x "$demo" ] || { echo "deviation-table: $demo not built (cmake --build build)" >&2; exit 1; }
echo "| field | kernel | MC mean / RMS / p95 / max | BT mean / RMS / p95 / max | exact kernel mean / max | BT/MC mean, max |"
echo "| --- | --- | --- | --- | --- | --- |"
for kernel in prefiltered-bspline catmull-rom; do
  for field in sphere torus marschner-lobb; do
    for n in 41 64; do
      "$demo" --field "$field" --n "$n" --kernel "$kernel" --no-render | awk -v f="$field $n^3" -v k="$kernel" '
        function row(a) { return sprintf("%.3g / %.3g / %.3g / %.3g", a[1], a[2], a[3], a[4]) }
        /^  MC \(vtkMarchingCubes\)/ { n = split($0, w, " "); mc[1] = w[n-3]; mc[2] = w[n-2]; mc[3] = w[n-1]; mc[4] = w[n] }
        /^  BT exact surface/ { n = split($0, w, " "); bt[1] = w[n-3]; bt[2] = w[n-2]; bt[3] = w[n-1]; bt[4] = w[n] }
        /^  exact kernel reconstruction/ { n = split($0, w, " "); ex[1] = w[n-3]; ex[4] = w[n] }
        END {
          if (mc[1] == "" || bt[1] == "") { print "deviation-table: no figures for " f " " k > "/dev/stderr"; exit 1 }
          printf "| %s | %s | %s | %s | %.3g / %.3g | %.3g, %.3g |\n", f, k, row(mc), row(bt), ex[1], ex[4], bt[1] / mc[1], bt[4] / mc[4]
        }'
    done
  done
done
