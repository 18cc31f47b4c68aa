#!/usr/bin/env bash
# `make fuzz`: builds the libFuzzer targets of fuzz/ with clang into their own
# folder (build-fuzz/: -fsanitize=fuzzer,address,undefined; only the libraries
# the targets need are built) and runs each for a given time, then writes a
# summary per target: executions, exec/s, corpus size, peak RSS and the result
# (ok, or the kind of finding with its reproducer). docs/reliability.md,
# "Fuzzing", describes the targets.
#
#   scripts/fuzz.sh [--seconds=60] [--targets=a,b,...] [--dir=build-fuzz] [--jobs=N]
#                   [--build-only] [--if-available] [--fresh-corpus] [--summary=FILE]
#                   [--seed=N] [--workers=N] [--rounds=N]
#
#   FUZZ_SECONDS, FUZZ_TARGETS, FUZZ_JOBS   the same as the flags (flags win)
#   --if-available   exit 0 with a note when clang or libFuzzer is missing
#                    (what `make test` uses), instead of failing
#   --fresh-corpus   start from the committed seeds only, in build-fuzz/corpus-fresh/
#                    (what `make test` uses: libFuzzer first runs its whole working
#                    corpus, which after long runs takes minutes for plan_request)
#   --workers=N      N libFuzzer processes per target on the same working corpus
#                    (each its own seed and log, <target>.<i>.log; they pick up
#                    each other's new inputs as libFuzzer rereads the folder):
#                    the summary adds their executions and rates (default 1)
#   --rounds=N       N runs of --seconds each per target, one after the other, each
#                    with its own seeds (with --fresh-corpus each starts again from
#                    the committed seeds); the summary has a row per round and their
#                    total (default 1). plan_request slows from ~150 to ~10 inputs/s
#                    per worker as its working corpus fills with large maps:
#                    fresh rounds keep its rate up for long campaigns
#   --seed=N         libFuzzer's random seed (default 0: a new one per run). `make
#                    test` fixes it: a fresh clone tries the same mutations in the
#                    same order every time (as far as the time limit lets it get)
#
# Each target fuzzes a working corpus build-fuzz/corpus/<target>/ that starts
# from the committed seeds (fuzz/corpus/<target>/) and the reproducers of
# crashes once found (fuzz/regressions/<target>/); what it finds stays there,
# not in the source tree. Findings go to build-fuzz/artifacts/<target>/
# (crash-*, timeout-*, leak-*, oom-*): copy one to fuzz/regressions/<target>/
# with the fix, and the gcc build's ctest test fuzz_<target> replays it.
# Exit status: 0 when no target found anything, 1 otherwise.
set -euo pipefail
cd "$(dirname "$0")/.."

SECONDS_PER_TARGET=${FUZZ_SECONDS:-60}
TARGETS=${FUZZ_TARGETS:-}
DIR=build-fuzz
JOBS=${FUZZ_JOBS:-$(nproc)}
BUILD_ONLY=0
IF_AVAILABLE=0
FRESH=0
SUMMARY=""
SEED=0
WORKERS=1
ROUNDS=1
for a in "$@"; do
  case "$a" in
    --seconds=*) SECONDS_PER_TARGET=${a#*=} ;;
    --targets=*) TARGETS=${a#*=} ;;
    --dir=*) DIR=${a#*=} ;;
    --jobs=*) JOBS=${a#*=} ;;
    --build-only) BUILD_ONLY=1 ;;
    --if-available) IF_AVAILABLE=1 ;;
    --fresh-corpus) FRESH=1 ;;
    --summary=*) SUMMARY=${a#*=} ;;
    --seed=*) SEED=${a#*=} ;;
    --workers=*) WORKERS=${a#*=} ;;
    --rounds=*) ROUNDS=${a#*=} ;;
    -h|--help) sed -n '2,41p' "$0"; exit 0 ;;
    *) echo "fuzz.sh: unknown argument $a" >&2; exit 2 ;;
  esac
done
SUMMARY=${SUMMARY:-$DIR/fuzz_summary.md}

# Every target, with the largest input it gets (-max_len, bytes) and the
# per-input time limit (-timeout, seconds). plan_request's harness gives the
# planner a 1 s deadline: a run past 10 s is the planner not honouring it.
declare -A MAX_LEN=(
  [snapshot]=65536 [snapshot_raw]=32768 [plan_request]=131072 [predict_request]=16384
  [plan_validation]=131072 [predict_validation]=16384
  [recorded_mission]=65536 [mission_config]=4096 [mesh_obj]=4096 [mesh_ply]=4096
  [point_cloud]=4096 [tsplib]=4096 [colmap]=4096)
ALL_TARGETS="snapshot snapshot_raw plan_request plan_validation predict_request predict_validation recorded_mission mission_config mesh_obj mesh_ply point_cloud tsplib colmap"
# The validation-only targets share the seeds of their end-to-end twins.
declare -A CORPUS=([plan_validation]=plan_request [predict_validation]=predict_request)
TIMEOUT_S=10
RSS_LIMIT_MB=2048
TARGETS=${TARGETS//,/ }
TARGETS=${TARGETS:-$ALL_TARGETS}

# clang and libFuzzer (Debian: clang, libclang-rt-dev; scripts/install_deps.sh --fuzz).
missing=""
command -v clang++ >/dev/null 2>&1 || missing="clang++"
if [[ -z "$missing" ]]; then
  rt=$(clang++ -print-file-name=libclang_rt.fuzzer-x86_64.a 2>/dev/null || true)
  if [[ ! -f "$rt" ]]; then
    rt="$(clang++ -print-runtime-dir 2>/dev/null || true)/libclang_rt.fuzzer-x86_64.a"
    [[ -f "$rt" ]] || missing="libFuzzer (libclang-rt-dev)"
  fi
fi
if [[ -n "$missing" ]]; then
  if ((IF_AVAILABLE)); then
    echo "[fuzz] skipped: no $missing (install with: bash scripts/install_deps.sh --fuzz)"
    exit 0
  fi
  echo "[fuzz] error: no $missing (install with: bash scripts/install_deps.sh --fuzz)" >&2
  exit 1
fi

if [[ ! -f "$DIR/CMakeCache.txt" ]]; then
  gen=$(command -v ninja >/dev/null 2>&1 && echo Ninja || echo "Unix Makefiles")
  san="-fsanitize=address,undefined,fuzzer-no-link -fno-sanitize-recover=undefined -fno-sanitize=vptr"
  san+=" -fno-omit-frame-pointer"
  CC=clang CXX=clang++ cmake -S . -B "$DIR" -G "$gen" -DCMAKE_BUILD_TYPE=Fuzz -DPREDRECON_FUZZ=ON \
    -DBUILD_TESTING=OFF \
    -DCMAKE_C_FLAGS_FUZZ="-O2 -gline-tables-only" -DCMAKE_CXX_FLAGS_FUZZ="-O2 -gline-tables-only" \
    -DCMAKE_C_FLAGS="$san" -DCMAKE_CXX_FLAGS="$san" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" >/dev/null
fi
build_targets=()
for t in $TARGETS; do build_targets+=(--target "fuzz_$t"); done
echo "[fuzz] building ${TARGETS// /, } in $DIR (clang, ASan + UBSan + libFuzzer, -j$JOBS)"
build_start=$(date +%s)
cmake --build "$DIR" -j "$JOBS" "${build_targets[@]}"
echo "[fuzz] build took $(( $(date +%s) - build_start )) s"
((BUILD_ONLY)) && exit 0

# LibTorch's OpenMP threads must not spin (docs/spm.md).
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:symbolize=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}

mkdir -p "$(dirname "$SUMMARY")"
{
  echo "| target | seconds | executions | exec/s | corpus | peak RSS MB | result |"
  echo "|---|---:|---:|---:|---:|---:|---|"
} >"$SUMMARY"
failed=0
for t in $TARGETS; do
  total_execs=0
  total_took=0
  for ((round = 0; round < ROUNDS; ++round)); do
    work="$DIR/corpus/$t"
    if ((FRESH)); then
      work="$DIR/corpus-fresh/$t"
      rm -rf "$work"
    fi
    art="$DIR/artifacts/$t"
    log="$DIR/logs/$t.log"
    mkdir -p "$work" "$art" "$(dirname "$log")"
    c=${CORPUS[$t]:-$t}
    seeds=("fuzz/corpus/$c")
    [[ -d "fuzz/regressions/$c" ]] && seeds+=("fuzz/regressions/$c")
    workers_note=""
    ((WORKERS > 1)) && workers_note=", $WORKERS workers"
    round_note=""
    ((ROUNDS > 1)) && round_note=", round $((round + 1))/$ROUNDS"
    echo "[fuzz] $t: ${SECONDS_PER_TARGET} s, -max_len=${MAX_LEN[$t]}$workers_note$round_note ($(date -u +%H:%M:%S))"
    start=$(date +%s)
    rc=0
    pids=()
    logs=()
    for ((w = 0; w < WORKERS; ++w)); do
      wlog=$log
      ((WORKERS > 1)) && wlog="$DIR/logs/$t.$w.log"
      ((ROUNDS > 1)) && wlog="${wlog%.log}.r$round.log"
      wseed=$SEED
      ((SEED != 0)) && wseed=$((SEED + round * WORKERS + w))
      logs+=("$wlog")
      # -reload: each worker rereads the corpus folder now and then and so picks
      # up what the others found.
      "$DIR/bin/fuzz_$t" -max_total_time="$SECONDS_PER_TARGET" -max_len="${MAX_LEN[$t]}" -timeout="$TIMEOUT_S" \
        -rss_limit_mb="$RSS_LIMIT_MB" -seed="$wseed" -reload=1 -print_final_stats=1 -artifact_prefix="$art/" \
        "$work" "${seeds[@]}" >"$wlog" 2>&1 &
      pids+=($!)
  done
  for pid in "${pids[@]}"; do wait "$pid" || rc=$?; done
  took=$(( $(date +%s) - start ))
  # Executions and rates add up over the workers; the peak RSS is the largest.
  stat() { cat "${logs[@]}" | awk -v k="stat::$1:" -v how="$2" \
    '$1 == k { n++; if (how == "max") { if ($2 > v) v = $2 } else v += $2 } END { if (n) print v }'; }
  execs=$(stat number_of_executed_units sum); rate=$(stat average_exec_per_sec sum); rss=$(stat peak_rss_mb max)
  log=${logs[0]}
  for l in "${logs[@]}"; do grep -q -E 'ERROR: |runtime error: ' "$l" && log=$l && break; done
  corpus=$(find "$work" -type f | wc -l)
  result="ok"
  stop=0
  if ((rc == 72)) && grep -q "libFuzzer: run interrupted" "${logs[@]}"; then
    # SIGINT/SIGTERM: stopped early, by hand or by a session's end; no finding.
    result="interrupted (no finding)"
    stop=1
  elif ((rc != 0)); then
    failed=1
    stop=1
    finding=$(ls -t "$art" 2>/dev/null | grep -E '^(crash|timeout|leak|oom)-' | head -1 || true)
    kind=$(grep -m1 -o -E 'ERROR: (AddressSanitizer|LeakSanitizer|UndefinedBehaviorSanitizer|libFuzzer): [a-zA-Z-]+' \
      "$log" || grep -m1 -o -E 'runtime error: .{0,60}' "$log" || echo "exit $rc")
    result="**${kind}** ${finding:+$art/$finding}"
    echo "[fuzz] $t: $kind; log: $log"
  fi
  label=$t
  ((ROUNDS > 1)) && label="$t (round $((round + 1)))"
  echo "| $label | $took | ${execs:-?} | ${rate:-?} | $corpus | ${rss:-?} | $result |" >>"$SUMMARY"
  echo "[fuzz] $t: ${execs:-?} executions in $took s, $result"
  total_execs=$((total_execs + ${execs:-0}))
  total_took=$((total_took + took))
  ((stop)) && break
  done
  if ((ROUNDS > 1)); then
    echo "| $t (total) | $total_took | $total_execs | $((total_execs / (total_took > 0 ? total_took : 1))) | | | |" >>"$SUMMARY"
  fi
done
echo "[fuzz] summary ($SUMMARY):"
cat "$SUMMARY"
exit $failed
