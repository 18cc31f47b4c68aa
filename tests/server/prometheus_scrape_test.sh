#!/usr/bin/env bash
# ctest prometheus_scrape (issue 14, item 6): a real Prometheus server
# (Debian's prometheus package) scrapes predrecon-server --metrics_listen on
# loopback, and a metric the server counted is read back through
# Prometheus's HTTP API. Skips (exit 77) without prometheus or python3.
#
#   prometheus_scrape_test.sh SERVER_BIN PROBE_BIN
set -uo pipefail
server_bin=$1 probe_bin=$2
command -v prometheus >/dev/null || { echo "SKIP: no prometheus (apt-get install prometheus)"; exit 77; }
command -v python3 >/dev/null || { echo "SKIP: no python3"; exit 77; }
work=$(mktemp -d)
server_pid="" prom_pid=""
cleanup() {
  [[ -n "$prom_pid" ]] && kill "$prom_pid" 2>/dev/null && wait "$prom_pid" 2>/dev/null
  [[ -n "$server_pid" ]] && kill -TERM "$server_pid" 2>/dev/null && wait "$server_pid" 2>/dev/null
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*"; for f in "$work"/*.log; do echo "--- $f"; tail -n 20 "$f"; done; exit 1; }

"$server_bin" --listen=127.0.0.1:0 --services=planner --metrics_listen=127.0.0.1:0 --grace_period_s=1 \
  >"$work/server.log" 2>&1 &
server_pid=$!
for _ in $(seq 1 200); do grep -q "metrics on" "$work/server.log" && break; sleep 0.1; done
address=$(sed -n 's/.*listening on \([^ ]*\).*/\1/p' "$work/server.log" | head -n 1)
metrics_port=$(sed -n 's|.*metrics on http://[^:]*:\([0-9]*\)/metrics.*|\1|p' "$work/server.log" | head -n 1)
[[ -n "$address" && -n "$metrics_port" ]] || fail "predrecon-server did not start with a metrics endpoint"
# Health checks through predrecon-probe (it checks every service), counted by the server.
for _ in 1 2 3; do "$probe_bin" --target="$address" >/dev/null 2>&1 || fail "predrecon-probe failed"; done

prom_port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
cat >"$work/prometheus.yml" <<YAML
global:
  scrape_interval: 1s
scrape_configs:
  - job_name: predrecon
    static_configs:
      - targets: ["127.0.0.1:$metrics_port"]
YAML
prometheus --config.file="$work/prometheus.yml" --storage.tsdb.path="$work/tsdb" \
  --web.listen-address="127.0.0.1:$prom_port" >"$work/prometheus.log" 2>&1 &
prom_pid=$!

# Ask Prometheus (not the server) until the scraped value is there, up to 60 s.
query='grpc_server_handled_total{grpc_service="grpc.health.v1.Health",grpc_method="Check",grpc_code="OK"}'
value=$(python3 - "$prom_port" "$query" <<'PY'
import json, sys, time, urllib.parse, urllib.request
port, query = sys.argv[1], sys.argv[2]
url = f"http://127.0.0.1:{port}/api/v1/query?" + urllib.parse.urlencode({"query": query})
end = time.time() + 60
while time.time() < end:
    try:
        with urllib.request.urlopen(url, timeout=5) as r:
            result = json.load(r)["data"]["result"]
        if result:
            print(result[0]["value"][1])
            sys.exit(0)
    except Exception:
        pass
    time.sleep(0.5)
sys.exit(1)
PY
) || fail "Prometheus never returned $query"
# What the endpoint itself says (nothing else calls the server meanwhile).
direct=$(python3 - "$metrics_port" <<'PY'
import sys, urllib.request
text = urllib.request.urlopen(f"http://127.0.0.1:{sys.argv[1]}/metrics", timeout=5).read().decode()
key = 'grpc_server_handled_total{grpc_service="grpc.health.v1.Health",grpc_method="Check",grpc_code="OK"} '
print(next(l[len(key):] for l in text.splitlines() if l.startswith(key)))
PY
) || fail "the metrics endpoint has no health-check counter"
echo "Prometheus read back $query = $value; the endpoint says $direct"
[[ "$value" == "$direct" && "$value" -ge 3 ]] || fail "Prometheus says $value, the endpoint $direct (expected >= 3)"
up=$(python3 -c "import json,urllib.request; print(json.load(urllib.request.urlopen('http://127.0.0.1:$prom_port/api/v1/query?query=up'))['data']['result'][0]['value'][1])")
[[ "$up" == "1" ]] || fail "target not up in Prometheus ($up)"
echo "PASS: Prometheus scraped predrecon-server's /metrics (up = 1)"
