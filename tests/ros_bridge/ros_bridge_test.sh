#!/usr/bin/env bash
# predrecon-ros end to end (issue 16, item 2): a real roscore, the simulator as
# a ROS vehicle (predrecon-ros-sim: /clock at 2x the wall clock, odometry,
# depth + camera_info, following the setpoints) and the bridge flying a
# box_house mission through it with embedded services, for at most 600 s of
# simulated flight (2x: a plan's compute time, about 0.2 s of wall time, is
# 0.4 s of flight; at 4x, 0.8 s, one run in five collided: docs/onboard.md). Passes when the mission ends normally (COMPLETE, or a
# budget: whether the planner says COMPLETE on its own is issue 12's), with no
# collision, >= 90 % of the true surface covered by the capture triggers, the
# depth stream in the map and no coverage figure the bridge cannot know.
#
#   ros_bridge_test.sh BIN_DIR SOURCE_DIR
set -euo pipefail
BIN=$1
SRC=$2
WORK=$(mktemp -d /tmp/predrecon_ros_test.XXXXXX)
PORT=$((12000 + RANDOM % 2000))
export ROS_MASTER_URI=http://localhost:$PORT ROS_HOME=$WORK/home ROS_LOG_DIR=$WORK/log
pids=()
passed=0
cleanup() {
  for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done
  sleep 1
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
  # The bag is about 100 MB: kept only to look at a failure.
  if ((passed)); then rm -rf "$WORK"; else echo "[ros_test] outputs kept in $WORK"; fi
}
trap cleanup EXIT

roscore -p "$PORT" >"$WORK/roscore.log" 2>&1 &
pids+=($!)
for _ in $(seq 100); do rosparam list >/dev/null 2>&1 && break; sleep 0.2; done
rosparam set /use_sim_time true

"$BIN/predrecon-ros-sim" _scene:=box_house _speed:=2 _summary:="$WORK/sim.json" >"$WORK/sim.log" 2>&1 &
sim=$!
pids+=($sim)
for _ in $(seq 100); do rosparam get /predrecon_sim/target_max >/dev/null 2>&1 && break; sleep 0.2; done
vec() { rosparam get "$1" | python3 -c "import sys, yaml; print(','.join(str(v) for v in yaml.safe_load(sys.stdin)))"; }
lo=$(vec /predrecon_sim/target_min)
hi=$(vec /predrecon_sim/target_max)
echo "[ros_test] box_house target bounds $lo .. $hi; roscore on port $PORT; work in $WORK"

# The first 35 s of wall time (about 70 s of flight) recorded with rosbag's
# record, for predrecon-replan-bag below.
/usr/lib/rosbag/record -O "$WORK/flight.bag" /odometry /depth/image /depth/camera_info >"$WORK/record.log" 2>&1 &
recorder=$!
pids+=($recorder)

cd "$SRC"  # models/spm.weights
timeout 420 "$BIN/predrecon-ros" _target_min:="$lo" _target_max:="$hi" _out_dir:="$WORK/out" \
    _max_flight_time_s:=600 >"$WORK/bridge.log" 2>&1 &
bridge=$!
sleep 35
kill -INT "$recorder"
wait "$recorder" || true
if ! wait "$bridge"; then
  echo "[ros_test] predrecon-ros failed:"; tail -20 "$WORK/bridge.log"; exit 1
fi
kill -INT "$sim"
wait "$sim" || true
tail -3 "$WORK/bridge.log"
cat "$WORK/sim.json"
python3 - "$WORK" <<'PY'
import json, sys
work = sys.argv[1]
report = json.load(open(f"{work}/out/report.json"))
sim = json.load(open(f"{work}/sim.json"))
problems = []
if report["stop_reason"].startswith("error"):
    problems.append(f"the mission failed: {report['stop_reason']}")
if sim["collisions"] != 0:
    problems.append(f"{sim['collisions']} collisions")
if sim["coverage"] < 0.90:
    problems.append(f"coverage {sim['coverage']:.3f} < 0.90")
if report["map"]["depth_frames"] < 100:
    problems.append(f"only {report['map']['depth_frames']} depth frames reached the map")
if "coverage" in report:
    problems.append("report.json has a coverage figure without a ground truth")
print(f"[ros_test] completed {report['completed']} ({report['stop_reason'][:100]}), path {report['path_length_m']:.1f} m, "
      f"{report['planning_cycles']} cycles, {report['map']['depth_frames']} depth frames; simulator: "
      f"{sim['collisions']} collisions, coverage {100 * sim['coverage']:.1f} %, {sim['captures']} captures")
if problems:
    print("[ros_test] FAIL: " + "; ".join(problems))
    sys.exit(1)
print("[ros_test] mission PASS")
PY

# predrecon-replan-bag (issue 16, item 3) on the recorded bag: the map rebuilt
# from its depth images and odometry, three replans along it.
ls -la "$WORK/flight.bag"
"$BIN/predrecon-replan-bag" --bag="$WORK/flight.bag" --target_min="$lo" --target_max="$hi" --at=20,40,60 \
    --out="$WORK/replan" --spm=none | tee "$WORK/replan.log"
python3 - "$WORK" <<'PY'
import json, sys
work = sys.argv[1]
r = json.load(open(f"{work}/replan/replans.json"))
problems = []
if len(r["replans"]) != 3:
    problems.append(f"{len(r['replans'])} replans, not 3")
frames = [p["depth_frames"] for p in r["replans"]]
if frames != sorted(frames) or frames[0] < 20:
    problems.append(f"depth frames along the bag {frames}: not growing from >= 20")
for p in r["replans"]:
    if p["status"] not in ("PLAN_STATUS_OK", "PLAN_STATUS_APPROXIMATE") or p["trajectory_s"] <= 0:
        problems.append(f"t {p['time_s']}: {p['status']} ({p['message'][:80]})")
if r["dropped_frames"] > 2:
    problems.append(f"{r['dropped_frames']} depth frames dropped")
print(f"[ros_test] bag {r['length_s']:.0f} s, {r['depth_frames']} depth frames, replans: " +
      ", ".join(f"t {p['time_s']:.0f} s {p['status']} {p['trajectory_s']:.1f} s" for p in r["replans"]))
if problems:
    print("[ros_test] FAIL: " + "; ".join(problems))
    sys.exit(1)
print("[ros_test] bag replanning PASS")
PY
passed=1
