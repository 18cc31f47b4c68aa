#!/usr/bin/env bash
# ctest plan_example (docs/python.md): starts predrecon-server on a free
# loopback port, runs the Python client's example on a recorded mission (the
# small_mission fixture) and checks the answer: Plan answered OK with a
# trajectory, and the same plan as the one recorded (the planner is
# deterministic). Exit 77 (ctest SKIP_RETURN_CODE) when the Python client
# cannot run here: no grpc/protobuf module or no generated client.
#
#   plan_example_test.sh SERVER_BIN PYTHON BUILD_PYTHON_DIR MISSION_FILE
set -uo pipefail
server_bin=$1 python=$2 pydir=$3 mission=$4

if ! "$python" -c 'import grpc, google.protobuf' 2>/dev/null; then
  echo "SKIP: $python cannot import grpc and google.protobuf (Debian: apt-get install python3-grpcio python3-protobuf; scripts/install_deps.sh installs them)"
  exit 77
fi
if [[ ! -f "$pydir/predrecon/v1/planner_pb2_grpc.py" ]]; then
  echo "SKIP: no generated Python client in $pydir (grpc_python_plugin was not found at configure time: Debian's protobuf-compiler-grpc)"
  exit 77
fi
[[ -f "$mission" ]] || { echo "FAIL: no recorded mission $mission (the small_mission fixture)"; exit 1; }

work=$(mktemp -d)
server_pid=""
cleanup() {
  if [[ -n "$server_pid" ]] && kill -0 "$server_pid" 2>/dev/null; then
    kill -TERM "$server_pid"; wait "$server_pid" 2>/dev/null
  fi
  rm -rf "$work"
}
trap cleanup EXIT

"$server_bin" --listen=127.0.0.1:0 --services=planner --grace_period_s=1 >"$work/server.log" 2>&1 &
server_pid=$!
target=""
for _ in $(seq 1 200); do
  target=$(sed -n 's/^predrecon-server listening on \([^ ]*\) .*/\1/p' "$work/server.log")
  [[ -n "$target" ]] && break
  kill -0 "$server_pid" 2>/dev/null || break
  sleep 0.1
done
if [[ -z "$target" ]]; then
  echo "FAIL: predrecon-server did not say where it listens:"; cat "$work/server.log"; exit 1
fi
echo "server on $target"

# The example as installed in the build tree (it finds build/python itself).
"$python" "$pydir/examples/plan_example.py" --target="$target" --mission="$mission" --deadline_s=60 \
  >"$work/out.txt" 2>"$work/err.txt"
rc=$?
cat "$work/out.txt"; cat "$work/err.txt" >&2
fail=0
check() {  # check DESCRIPTION EXTENDED-REGEX
  if grep -Eq "$2" "$work/out.txt"; then echo "ok: $1"; else echo "FAIL: $1 (no line matching '$2')"; fail=1; fi
}
[[ $rc -eq 0 ]] || { echo "FAIL: plan_example.py exited $rc"; fail=1; }
check "the recording was read" '^mission .*cycles=[1-9][0-9]*$'
check "Plan answered OK with a trajectory" '^response: status=PLAN_STATUS_OK .*trajectory: [1-9][0-9]* control points, [0-9.]*[1-9][0-9.]* s'
check "the same plan as recorded" '^same plan as recorded: yes$'

# A bad recording is an error on stderr with exit 3, not a trace.
printf 'not a recording' >"$work/bad.prmission"
"$python" "$pydir/examples/plan_example.py" --target="$target" --mission="$work/bad.prmission" \
  >"$work/bad_out.txt" 2>"$work/bad_err.txt"
bad_rc=$?
if [[ $bad_rc -eq 3 ]] && grep -q "not a recorded mission\|corrupt\|truncated" "$work/bad_err.txt"; then
  echo "ok: a corrupt recording exits 3 with '$(head -c 120 "$work/bad_err.txt")'"
else
  echo "FAIL: a corrupt recording gave exit $bad_rc: $(cat "$work/bad_err.txt")"; fail=1
fi
exit $fail
