#!/usr/bin/env bash
# ctest fleet_three_drones (issue 14, item 3): predrecon-fleet starts one
# predrecon-server (planner + SPM with the shipped weights) on loopback and flies
# three small box-house missions against it at once. Each drone must fly its
# own mission with its own id and outputs, collide never, cover most of the
# house, use the shared SPM, and the fleet summary must agree with the
# drones' own reports. The three fly the same mission from the same start,
# and a mission is deterministic in simulated time whoever else calls the
# server (the SPM answers each call bit for bit as it would alone; Plan's
# budgets are counts): their reports must agree figure for figure. The
# server's queue wait is raised so that no call is shed: a shed call makes a
# drone hold and retry, which is the load-dependent path the overload tests
# cover (loadtest, server admission tests), not this one.
#
#   fleet_test.sh BIN_DIR [SANITIZER]
# Under a sanitizer build (SANITIZER: address, thread) the missions are 30 s
# of flight, and the coverage and plan-count bars lower to match: the point
# there is three clients and one server running at once under the sanitizer.
set -uo pipefail
bin=$1
sanitizer=${2:-}
flight_s=120 min_coverage=0.6 min_plans=5
if [[ -n "$sanitizer" ]]; then flight_s=30 min_coverage=0.1 min_plans=2; fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
rc=0
"$bin/predrecon-fleet" --drones=3 --out="$out" --progress_period_s=30 --server_args="--max_queue_wait_ms=120000" -- \
  --max_flight_time_s=$flight_s --image_width=160 --image_height=90 --coverage_density=4 --pictures=false \
  --capture_period_s=1 || rc=$?
# 0: all completed; 3: some ended on a budget (the flight budget is short of the
# whole house on purpose); anything else is a failure to run.
if [[ $rc != 0 && $rc != 3 ]]; then
  echo "FAIL: predrecon-fleet exited $rc"
  for f in "$out"/server.log "$out"/drone-*/fly.log; do echo "== $f"; tail -n 20 "$f"; done
  exit 1
fi
python3 - "$out" "$min_coverage" "$min_plans" <<'PY'
import json, os, sys
out, min_coverage, min_plans = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
fleet = json.load(open(os.path.join(out, "fleet.json")))
f, rows = fleet["fleet"], fleet["per_drone"]
problems = []
def check(ok, what):
    if not ok:
        problems.append(what)
check(f["drones"] == 3 and len(rows) == 3, "3 drones in the summary")
check(f["reports_missing"] == 0, "every drone wrote a report")
check(f["server_started_here"] and f["server_cpu_s"] and f["server_cpu_s"] > 0, "the server's CPU time measured")
check(f["server_peak_rss_mb"] and f["server_peak_rss_mb"] > 50, "the server's peak RSS measured")
ids = [r["drone_id"] for r in rows]
check(ids == ["drone-1", "drone-2", "drone-3"], "drone ids drone-1..3, got %s" % ids)
completed = 0
for r in rows:
    rep = json.load(open(os.path.join(r["out"], "report.json")))
    d = r["drone_id"]
    check(rep["drone_id"] == d, "%s: its report names it (%s)" % (d, rep["drone_id"]))
    check(rep["planner"] == f["server"] and rep["spm"] == f["server"], "%s: flew against the fleet's server" % d)
    check(rep["collisions"] == 0, "%s: %s collisions" % (d, rep["collisions"]))
    check(rep["coverage"] >= min_coverage, "%s: coverage %.3f < %.2f" % (d, rep["coverage"], min_coverage))
    check(rep["predictions"] >= 1 and rep["spm_errors"] == 0, "%s: the shared SPM answered (%s predictions, %s errors)"
          % (d, rep["predictions"], rep["spm_errors"]))
    check((r["plan_rpc_ms"] or {}).get("count", 0) >= min_plans, "%s: at least %d Plan calls" % (d, min_plans))
    # One server keeps every drone's map and ESDF (8 drones by default): a
    # drone's first plan is its one miss, every later one a cache hit.
    cache = rep.get("planner_map_cache", {})
    hits = cache.get("updated", 0) + cache.get("reused", 0)
    check(cache.get("miss", 0) == 1 and cache.get("off", 0) == 0 and cache.get("unknown", 0) == 0 and hits >= 1,
          "%s: planner cache %s (one miss, then hits)" % (d, cache))
    check(r["coverage"] == rep["coverage"] and r["path_length_m"] == rep["path_length_m"],
          "%s: the summary's figures are the report's" % d)
    check(os.path.isfile(os.path.join(r["out"], "fly.log")), "%s: its log kept" % d)
    completed += bool(rep["completed"])
reports = [json.load(open(os.path.join(r["out"], "report.json"))) for r in rows]
for key in ("coverage", "path_length_m", "images", "flight_time_s", "planning_cycles", "predictions", "failed_cycles"):
    values = [rep.get(key) for rep in reports]
    check(values[0] is not None and values.count(values[0]) == 3,
          "the same mission flown three times against one server gives the same %s, got %s" % (key, values))
check(f["missions_completed"] == completed, "missions_completed = %d, the reports say %d" % (f["missions_completed"], completed))
md = open(os.path.join(out, "fleet.md")).read()
check(all(("| %s | box_house |" % d) in md for d in ids), "fleet.md has a row per drone")
if problems:
    print("FAIL:", "; ".join(problems))
    sys.exit(1)
print("ok: 3 drones, %d completed, coverage %s, server %.1f CPU s in %.0f s wall, peak RSS %.0f MB" % (
    completed, ", ".join("%.1f %%" % (100 * r["coverage"]) for r in rows), f["server_cpu_s"], f["wall_s"],
    f["server_peak_rss_mb"]))
PY
