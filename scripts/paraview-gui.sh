#!/usr/bin/env bash
# The ParaView GUI with the installed BTVol plugin, under a private Xvfb (or $DISPLAY):
#   bash scripts/paraview-gui.sh PLUGIN_DIR OUT_DIR
# PLUGIN_DIR: the installed plugin folder (<prefix>/lib/paraview-5.11/plugins/BTVol, from
# `cmake --install build --prefix <prefix>`), given to ParaView as PV_PLUGIN_PATH, which
# loads it at start-up as Tools > Manage Plugins would. Runs the GUI twice with a fresh
# settings folder (no welcome dialog), 1600x1000:
#   1. paraview/btvol_gui.py builds BT Synthetic Volume -> BT Isosurface (iso 50):
#      OUT_DIR/paraview-gui.png and OUT_DIR/gui.json (plugin present, surface counts);
#   2. the same, then the Properties panel's "?" (paraview/btvol_gui_help.xml, Qt test
#      playback): OUT_DIR/paraview-help.png, the help window with btvol's page.
# Fails when a window does not appear in time. Needs paraview, xdotool, xwininfo and
# ImageMagick's import (scripts/install-deps.sh).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
if [ $# -ne 2 ]; then
  echo "usage: bash scripts/paraview-gui.sh PLUGIN_DIR OUT_DIR" >&2
  exit 2
fi
plugin_dir="$(cd "$1" && pwd)"
mkdir -p "$2"
out="$(cd "$2" && pwd)"
if [ -z "${DISPLAY:-}" ]; then
  exec bash "$here/with-xvfb.sh" bash "$0" "$plugin_dir" "$out"
fi
[ -f "$plugin_dir/BTVol.so" ] || { echo "paraview-gui: no BTVol.so in $plugin_dir" >&2; exit 1; }
if [ ! -f /usr/lib/python3/dist-packages/paraview/simple.py ]; then
  export PYTHONPATH="${BTVOL_DEPS_DIR:-/opt/btvol}/python3-paraview/usr/lib/python3/dist-packages${PYTHONPATH:+:$PYTHONPATH}"
fi
export PV_PLUGIN_PATH="$plugin_dir"
work="$(mktemp -d)"
pid=""
trap '[ -n "$pid" ] && kill "$pid" 2>/dev/null; rm -rf "$work"' EXIT
export HOME="$work/home" XDG_RUNTIME_DIR="$work/run"
mkdir -p "$HOME/.config/ParaView" "$XDG_RUNTIME_DIR"
chmod 700 "$XDG_RUNTIME_DIR"
printf '[General]\nGeneralSettings.ShowWelcomeDialog=false\n' > "$HOME/.config/ParaView/ParaView5.11.0.ini"

wait_window() { # NAME SECONDS: the id of the visible window called NAME
  for _ in $(seq "$2"); do
    id=$(xdotool search --onlyvisible --name "^$1\$" 2>/dev/null | head -1 || true)
    [ -n "$id" ] && { echo "$id"; return 0; }
    sleep 1
  done
  echo "paraview-gui: no window \"$1\" after $2 s (log: $out/paraview.log)" >&2
  return 1
}
run_gui() { # SUMMARY [--test-script=FILE]
  rm -f "$1"
  BTVOL_GUI_SUMMARY="$1" paraview --script="$root/paraview/btvol_gui.py" "${@:2}" \
    >"$out/paraview.log" 2>&1 &
  pid=$!
  main=$(wait_window "ParaView 5.11.0" 90)
  xdotool windowmove "$main" 0 0 windowsize "$main" 1600 1000
  for _ in $(seq 90); do [ -s "$1" ] && break; sleep 1; done
  [ -s "$1" ] || { echo "paraview-gui: btvol_gui.py wrote no summary" >&2; return 1; }
}
stop_gui() { kill "$pid" 2>/dev/null || true; wait "$pid" 2>/dev/null || true; pid=""; }

run_gui "$out/gui.json"
sleep 3 # the first render
import -window root -crop 1600x1000+0+0 "$out/paraview-gui.png"
stop_gui
run_gui "$work/help.json" --test-script="$root/paraview/btvol_gui_help.xml"
help=$(wait_window "ParaView Online Help" 30)
sleep 2 # the page
import -window "$help" "$out/paraview-help.png"
stop_gui
echo "paraview-gui: $(cat "$out/gui.json")"
echo "paraview-gui: $out/paraview-gui.png, $out/paraview-help.png"
