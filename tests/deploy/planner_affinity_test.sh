#!/usr/bin/env bash
# ctest planner_affinity (issue 14, item 4): two planner replicas and the SPM
# (three predrecon-server processes) behind HAProxy with the repository's
# config (deploy/haproxy/predrecon.cfg), on loopback. predrecon-loadtest
# replays the small mission's recording as DRONES drones, closed loop, through
# the proxy; the replicas' own metrics (predrecon_planner_map_cache_total)
# say how their per-drone caches served the plans. Once with drone affinity
# (balance hdr(x-drone-id)) and once without (balance random: each call to
# either replica; HAProxy 2.6's roundrobin kept each client connection on one
# replica here, which is affinity by accident), each on fresh
# replicas. With affinity each drone misses once, on the one replica it is
# sent to, and the hit rate is >= 95 %; without, drones reach both replicas.
# Prints both hit rates. Skips (77) without haproxy.
#
#   planner_affinity_test.sh SOURCE_DIR BIN_DIR RECORDING
set -uo pipefail
src=$1 bin=$2 recording=$3
command -v haproxy >/dev/null || { echo "SKIP: no haproxy (scripts/install_deps.sh --with=haproxy)"; exit 77; }
[[ -f "$recording" ]] || { echo "FAIL: no recording $recording (the small_mission fixture)"; exit 1; }
work=$(mktemp -d)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null; done
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*"; for f in "$work"/*.log; do echo "--- $f"; tail -n 15 "$f"; done; exit 1; }
drones=4
calls=100

# start_server NAME ARGS...: sets ${NAME}_address and ${NAME}_metrics (port).
start_server() {
  local name=$1
  shift
  "$bin/predrecon-server" --listen=127.0.0.1:0 --metrics_listen=127.0.0.1:0 --grace_period_s=1 "$@" \
    >"$work/$name.log" 2>&1 &
  pids+=($!)
  for _ in $(seq 1 300); do grep -q "metrics on" "$work/$name.log" && break; sleep 0.1; done
  local address port
  address=$(sed -n 's/.*listening on \([^ ]*\).*/\1/p' "$work/$name.log" | head -n 1)
  port=$(sed -n 's|.*metrics on http://[^:]*:\([0-9]*\)/metrics.*|\1|p' "$work/$name.log" | head -n 1)
  [[ -n "$address" && -n "$port" ]] || fail "$name did not start"
  printf -v "${name}_address" '%s' "$address"
  printf -v "${name}_metrics" '%s' "$port"
}
free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
# cache_counts PORT: "miss updated reused" of a replica's metrics.
cache_counts() {
  python3 - "$1" <<'PY'
import re, sys, urllib.request
text = urllib.request.urlopen("http://127.0.0.1:%s/metrics" % sys.argv[1], timeout=5).read().decode()
n = {k: 0 for k in ("miss", "updated", "reused")}
for m in re.finditer(r'^predrecon_planner_map_cache_total\{outcome="(\w+)"\} (\d+)$', text, re.M):
    if m.group(1) in n:
        n[m.group(1)] = int(m.group(2))
print(n["miss"], n["updated"], n["reused"])
PY
}

start_server spm --services=spm --spm_weights="$src/models/spm.weights"

# run BALANCE LABEL: fresh replicas and proxy, one load run; sets
# ${LABEL}_misses, ${LABEL}_plans, ${LABEL}_reached (replicas that saw plans).
run() {
  local balance=$1 label=$2
  local first=${#pids[@]}
  start_server p1 --services=planner --planner_cache_drones=8
  start_server p2 --services=planner --planner_cache_drones=8
  local port
  port=$(free_port)
  PREDRECON_LISTEN=127.0.0.1:$port PREDRECON_PLANNER_1=$p1_address PREDRECON_PLANNER_2=$p2_address \
    PREDRECON_SPM=$spm_address PREDRECON_BALANCE=$balance \
    haproxy -db -f "$src/deploy/haproxy/predrecon.cfg" >"$work/haproxy_$label.log" 2>&1 &
  pids+=($!)
  sleep 1
  "$bin/predrecon-loadtest" --target=127.0.0.1:$port --recordings="$recording" --drones=$drones \
    --mode=closed --concurrency=2 --count=$calls --rpcs=plan --deadline_ms=60000 --progress_period_s=0 \
    --out="$work/load_$label" >"$work/load_$label.log" 2>&1 || fail "predrecon-loadtest ($label) failed"
  # The replicas' CPU time (user + system, /proc), start-up included.
  local cpu_s
  cpu_s=$(python3 - "${pids[$first]}" "${pids[$((first + 1))]}" <<'PY'
import os, sys
total = 0
for pid in sys.argv[1:]:
    fields = open("/proc/%s/stat" % pid).read().rsplit(")", 1)[1].split()
    total += int(fields[11]) + int(fields[12])
print("%.2f" % (total / os.sysconf("SC_CLK_TCK")))
PY
)
  local m1 u1 r1 m2 u2 r2
  read -r m1 u1 r1 < <(cache_counts "$p1_metrics")
  read -r m2 u2 r2 < <(cache_counts "$p2_metrics")
  printf -v "${label}_misses" '%s' $((m1 + m2))
  printf -v "${label}_plans" '%s' $((m1 + u1 + r1 + m2 + u2 + r2))
  local reached=0
  ((m1 + u1 + r1 > 0)) && reached=$((reached + 1))
  ((m2 + u2 + r2 > 0)) && reached=$((reached + 1))
  printf -v "${label}_reached" '%s' $reached
  local p50
  p50=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['rpcs']['Plan']['latency_ms']['p50'])" \
    "$work/load_$label/report.json" 2>/dev/null || echo "?")
  echo "$label ($balance): replica 1 miss/updated/reused $m1/$u1/$r1, replica 2 $m2/$u2/$r2;" \
    "replicas' CPU $cpu_s s for $((m1 + u1 + r1 + m2 + u2 + r2)) plans; Plan p50 $p50 ms"
  # This run's replicas and proxy go; the SPM stays.
  for p in "${pids[@]:$first}"; do kill -TERM "$p" 2>/dev/null; done
  for p in "${pids[@]:$first}"; do wait "$p" 2>/dev/null; done
  pids=("${pids[@]:0:$first}")
}

run "hdr(x-drone-id)" affinity
run random spread
rate() { python3 -c "print('%.1f' % (100.0 * (1 - $1 / $2)))"; }
echo "cache hit rate with affinity: $(rate $affinity_misses $affinity_plans) % ($affinity_misses misses in $affinity_plans plans, $drones drones)"
echo "cache hit rate without affinity: $(rate $spread_misses $spread_plans) % ($spread_misses misses in $spread_plans plans)"
((affinity_plans == calls)) || fail "the replicas counted $affinity_plans plans with affinity, not $calls"
((spread_plans == calls)) || fail "the replicas counted $spread_plans plans without affinity, not $calls"
((affinity_misses == drones)) || fail "with affinity every drone should miss once: $affinity_misses misses for $drones drones"
((affinity_reached == 2)) || fail "with affinity only $affinity_reached replica served plans (the hash put all $drones drones on one)"
((spread_misses > drones)) || fail "without affinity the drones should have reached both replicas: $spread_misses misses"
python3 -c "import sys; sys.exit(0 if 1 - $affinity_misses / $affinity_plans >= 0.95 else 1)" ||
  fail "hit rate with affinity below 95 %"
echo "ok"
