#!/usr/bin/env bash
# Runs ParaView's pvbatch on a script, on one process or with `mpiexec -n N`:
#   bash scripts/pvbatch.sh [-n N] [--no-x] SCRIPT [ARGS...]
# * ParaView's Python modules: python3-paraview when installed, else the copy that
#   scripts/install-deps.sh unpacks into $BTVOL_DEPS_DIR (default /opt/btvol), put on
#   PYTHONPATH (python3-paraview conflicts with python3-vtk9, which libvtk9-dev needs).
# * X: Debian's ParaView renders through X only; without $DISPLAY a private Xvfb is started
#   (scripts/with-xvfb.sh) unless --no-x is given or the arguments contain --no-screenshot.
# * MPI: -n N > 1 runs `mpiexec -n N pvbatch` (--allow-run-as-root as root, --oversubscribe
#   when N exceeds the cores).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
ranks=1
need_x=1
while [ $# -gt 0 ]; do
  case "$1" in
    -n) ranks="$2"; shift 2 ;;
    --no-x) need_x=0; shift ;;
    *) break ;;
  esac
done
case " $* " in *" --no-screenshot "*) need_x=0 ;; esac
if [ $# -lt 1 ]; then
  echo "usage: bash scripts/pvbatch.sh [-n RANKS] [--no-x] SCRIPT [ARGS...]" >&2
  exit 2
fi
command -v pvbatch >/dev/null || { echo "pvbatch: not found (bash scripts/install-deps.sh)" >&2; exit 1; }
if [ ! -f /usr/lib/python3/dist-packages/paraview/simple.py ]; then
  pv_py="${BTVOL_DEPS_DIR:-/opt/btvol}/python3-paraview/usr/lib/python3/dist-packages"
  if [ ! -f "$pv_py/paraview/simple.py" ]; then
    echo "pvbatch: ParaView's Python modules not found (bash scripts/install-deps.sh)" >&2
    exit 1
  fi
  export PYTHONPATH="$pv_py${PYTHONPATH:+:$PYTHONPATH}"
fi
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"; chmod 700 "$XDG_RUNTIME_DIR"
run=(pvbatch "$@")
if [ "$ranks" -gt 1 ]; then
  mpi=(mpiexec -n "$ranks")
  [ "$(id -u)" -eq 0 ] && mpi+=(--allow-run-as-root)
  [ "$ranks" -gt "$(nproc)" ] && mpi+=(--oversubscribe)
  # Open MPI passes the environment of mpiexec on to local ranks (PYTHONPATH, DISPLAY).
  # Shared-memory transfers without cross-memory attach, which containers often forbid.
  export OMPI_MCA_btl_vader_single_copy_mechanism="${OMPI_MCA_btl_vader_single_copy_mechanism:-none}"
  run=("${mpi[@]}" "${run[@]}")
fi
if [ "$need_x" -eq 1 ]; then
  exec bash "$here/with-xvfb.sh" "${run[@]}"
fi
exec "${run[@]}"
