#!/usr/bin/env bash
# The main job, `make mission`. The reconstruction mission itself (predrecon-fly
# over the default scene) lands with issue 6; until then this runs what exists
# and says so: it starts predrecon-server on a free loopback port, checks both
# services' health and lists them through reflection with predrecon-probe,
# then stops the server with SIGTERM and checks that it exited cleanly.
set -euo pipefail
BUILD_DIR=${1:-build}
BIN="$BUILD_DIR/bin"

if [[ -x "$BIN/predrecon-fly" ]]; then
  exec "$BIN/predrecon-fly" "${@:2}"
fi

echo "[mission] the reconstruction mission (predrecon-fly) is not built yet: it lands with issue 6."
echo "[mission] running what exists: the server, its health and its API."

log=$(mktemp)
trap 'rm -f "$log"; [[ -n "${pid:-}" ]] && kill "$pid" 2>/dev/null || true' EXIT
"$BIN/predrecon-server" --listen=127.0.0.1:0 --services=spm,planner --grace_period_s=2 >"$log" 2>&1 &
pid=$!
for _ in $(seq 1 100); do
  grep -q "listening on" "$log" && break
  sleep 0.1
done
address=$(sed -n 's/.*listening on \([^ ]*\).*/\1/p' "$log" | head -n 1)
if [[ -z "$address" ]]; then
  echo "[mission] error: predrecon-server did not start:" >&2
  cat "$log" >&2
  exit 1
fi
echo "[mission] $(head -n 1 "$log")"
echo "[mission] health:"
"$BIN/predrecon-probe" --target="$address" | sed 's/^/  /'
echo "[mission] services by reflection:"
"$BIN/predrecon-probe" --target="$address" --list | sed 's/^/  /'
kill -TERM "$pid"
set +e
wait "$pid"
rc=$?
set -e
pid=""
if [[ $rc -ne 0 ]]; then
  echo "[mission] error: predrecon-server exited with $rc after SIGTERM" >&2
  exit 1
fi
echo "[mission] predrecon-server stopped cleanly on SIGTERM (exit 0)."
echo "[mission] Planner plans (the hierarchical planner, GHPR pending); SurfacePrediction"
echo "[mission] validates requests and answers UNIMPLEMENTED until the SPM lands (issue 4); see README.md, Status."
