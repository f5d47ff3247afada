#!/usr/bin/env bash
# Regenerates README's surface deviation table: runs btvol_demo on the embedded default
# (the bucky, against its true field) and on each analytic field (41^3 and 64^3, the
# default kernel and Catmull-Rom) and prints one markdown row per case: mean / RMS /
# p95 / max closest-point distance in voxels for MC and the BT surface, mean / max for
# the exact kernel reconstruction, and BT/MC.
#   bash scripts/deviation-table.sh [build-dir]     (default build/, after cmake --build)
#   ONLY="bucky" bash scripts/deviation-table.sh    (rows whose label contains ONLY)
set -euo pipefail
demo="${1:-build}/cpp_demo/btvol_demo"
[ -x "$demo" ] || { echo "deviation-table: $demo not built (cmake --build build)" >&2; exit 1; }

# row LABEL KERNEL [demo arguments...]
row() {
  local label="$1" kernel="$2"
  shift 2
  case "$label" in *"${ONLY:-}"*) ;; *) return 0 ;; esac
  "$demo" --no-render --kernel "$kernel" "$@" | awk -v f="$label" -v k="$kernel" '
    function four(a) { return sprintf("%.3g / %.3g / %.3g / %.3g", a[1], a[2], a[3], a[4]) }
    function take(a) { n = split($0, w, " "); a[1] = w[n-3]; a[2] = w[n-2]; a[3] = w[n-1]; a[4] = w[n] }
    /^  MC \(vtkMarchingCubes\)/ { take(mc) }
    /^  BT exact surface/ { take(bt) }
    /^  exact kernel reconstruction/ { take(ex) }
    END {
      if (mc[1] == "" || bt[1] == "") { print "deviation-table: no figures for " f " " k > "/dev/stderr"; exit 1 }
      printf "| %s | %s | %s | %s | %.3g / %.3g | %.3g, %.3g |\n", f, k, four(mc), four(bt), ex[1], ex[4], bt[1] / mc[1], bt[4] / mc[4]
    }'
}

echo "| field | kernel | MC mean / RMS / p95 / max | BT mean / RMS / p95 / max | exact kernel mean / max | BT/MC mean, max |"
echo "| --- | --- | --- | --- | --- | --- |"
row "bucky 64^3 (default), iso 50" prefiltered-bspline
for kernel in prefiltered-bspline catmull-rom; do
  for field in sphere torus marschner-lobb; do
    for n in 41 64; do
      row "$field $n^3" "$kernel" --field "$field" --n "$n"
    done
  done
done
