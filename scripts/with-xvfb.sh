#!/usr/bin/env bash
# Runs a command with an X display (Debian's VTK 9.1 renders through X only): the current
# one when DISPLAY is set, else a private Xvfb that picks its own free display number
# (-displayfd: no start-up race, unlike `xvfb-run -a`) and is stopped afterwards.
#   bash scripts/with-xvfb.sh COMMAND [ARGS...]
set -euo pipefail
if [ -n "${DISPLAY:-}" ]; then
  exec "$@"
fi
if ! command -v Xvfb >/dev/null; then
  echo "with-xvfb: Xvfb not found (apt-get install xvfb)" >&2
  exit 1
fi
dfile="$(mktemp)"
# -noreset: by default Xvfb resets when its last client leaves, and a client connecting
# during the reset fails ("bad X server connection"): pvbatch ranks connect and leave in turn.
Xvfb -displayfd 3 -screen 0 1920x1080x24 -nolisten tcp -noreset 3>"$dfile" >/dev/null 2>&1 &
xpid=$!
cleanup() {
  kill "$xpid" 2>/dev/null || true
  wait "$xpid" 2>/dev/null || true
  rm -f "$dfile"
}
trap cleanup EXIT
for _ in $(seq 200); do
  [ -s "$dfile" ] && break
  if ! kill -0 "$xpid" 2>/dev/null; then
    echo "with-xvfb: Xvfb failed to start" >&2
    exit 1
  fi
  sleep 0.05
done
if [ ! -s "$dfile" ]; then
  echo "with-xvfb: Xvfb did not report a display within 10 s" >&2
  exit 1
fi
DISPLAY=":$(head -n 1 "$dfile" | tr -d '[:space:]')"
export DISPLAY
set +e
"$@"
rc=$?
exit "$rc"
