#!/bin/bash
# One server's capacity at the mission's cadence (docs/benchmarks.md, "Capacity of one server"):
# starts predrecon-server (SPM + planner, its defaults), replays N drones of the given recordings
# against it with predrecon-loadtest for DURATION seconds (Plan at the recorded cadence, Predict
# every 2 s), samples the server's RSS every 5 s, and writes OUT/{report.md,report.json,
# latency.png,rss.txt,peak_rss.txt}.
#   scripts/capacity.sh --drones=N --recordings=A.prmission,B.prmission [--duration_s=600]
#                       [--port=50071] [--out=out/capacity_N] [--build=build]
#                       [--server_args="--planner_cache_drones=10 ..."] (more predrecon-server flags)
set -euo pipefail
drones=""; recordings=""; duration=600; port=50071; out=""; build=build; server_args=""
for arg in "$@"; do
  case $arg in
    --drones=*) drones=${arg#*=} ;;
    --recordings=*) recordings=${arg#*=} ;;
    --duration_s=*) duration=${arg#*=} ;;
    --port=*) port=${arg#*=} ;;
    --out=*) out=${arg#*=} ;;
    --build=*) build=${arg#*=} ;;
    --server_args=*) server_args=${arg#*=} ;;
    *) echo "capacity.sh: unknown argument $arg" >&2; exit 2 ;;
  esac
done
if [ -z "$drones" ] || [ -z "$recordings" ]; then
  echo "capacity.sh: need --drones=N and --recordings=A[,B...]" >&2; exit 2
fi
out=${out:-out/capacity_$drones}
rm -rf "$out"; mkdir -p "$out"
OMP_WAIT_POLICY=PASSIVE "$build/bin/predrecon-server" --listen=127.0.0.1:$port --services=spm,planner \
  --spm_weights=models/spm.weights $server_args > "$out/server.log" 2>&1 &
server=$!
trap 'kill $server 2>/dev/null || true' EXIT
sleep 5
kill -0 $server || { echo "capacity.sh: the server did not start (see $out/server.log)" >&2; exit 1; }
( while kill -0 $server 2>/dev/null; do echo "$(date +%s) $(ps -o rss= -p $server || true)" >> "$out/rss.txt"; sleep 5; done ) &
sampler=$!
rc=0
"$build/bin/predrecon-loadtest" --target=127.0.0.1:$port --recordings="$recordings" --drones="$drones" \
  --mode=cadence --predict_period_s=2 --duration_s="$duration" --progress_period_s=60 --out="$out" || rc=$?
kill $server; wait $server 2>/dev/null || true
kill $sampler 2>/dev/null || true
sort -k2 -n "$out/rss.txt" | tail -1 | awk '{printf "%.2f GB\n", $2 / 1048576}' > "$out/peak_rss.txt"
echo "capacity.sh: $drones drones, peak server RSS $(cat "$out/peak_rss.txt"); $out/report.md"
exit $rc
