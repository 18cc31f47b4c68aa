#!/usr/bin/env bash
# The main job, `make mission`: predrecon-fly flies a reconstruction mission
# around the default scene (embedded services, the defaults of
# docs/mission.md), then this prints the report's main figures and where the
# outputs are. Extra arguments after the build folder go to predrecon-fly,
# e.g. `bash scripts/mission.sh build --scene=palace --out=out/palace`.
#
# After the flight, predrecon-eval-recon scores the images (CPU MVS over 400
# evenly spaced images at half scale, about 30 s here) and writes the
# precision, recall and F-score into report.json ("reconstruction").
# PREDRECON_MISSION_RECON=0 skips it.
#
# PREDRECON_MISSION_SMOKE=1 (the mission_script_smoke test) flies a short,
# low-resolution mission around the box house instead (not scored).
#
# Without a predrecon-fly binary it falls back to what it did before the
# client existed: start predrecon-server on a free loopback port, check both
# services' health, list them through reflection, stop it with SIGTERM.
set -euo pipefail
# LibTorch's OpenMP threads must not spin (docs/spm.md).
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
BUILD_DIR=${1:-build}
BIN="$BUILD_DIR/bin"

if [[ -x "$BIN/predrecon-fly" ]]; then
  args=()
  out="out/mission"
  if [[ "${PREDRECON_MISSION_SMOKE:-0}" == 1 ]]; then
    out="$BUILD_DIR/mission_smoke"
    args=(--scene=box_house --max_flight_time_s=30 --image_width=160 --image_height=90 --coverage_density=4
          --pictures=false --progress_period_s=10 "--out=$out")
  fi
  scene=""
  for a in "${@:2}"; do
    [[ "$a" == --out=* ]] && out="${a#--out=}"
    [[ "$a" == --scene=* ]] && scene="${a#--scene=}"
    [[ "$a" == --seed=* ]] && seed="${a#--seed=}"
  done
  [[ -n "${seed:-}" && "${seed}" != -* ]] && scene="seed:$seed"  # --seed=N wins over --scene, as in predrecon-fly
  echo "[mission] predrecon-fly ${args[*]} ${*:2}"
  start=$(date +%s)
  "$BIN/predrecon-fly" "${args[@]}" "${@:2}"
  report="$out/report.json"
  if [[ ! -f "$report" ]]; then
    echo "[mission] error: no report at $report" >&2
    exit 1
  fi
  # The figures as predrecon-fly wrote them (predrecon-eval-recon rewrites
  # report.json in its own layout when it adds the scores).
  field() { sed -n "s/^  \"$1\": \(.*\),\$/\1/p" "$report" | head -n 1; }
  summary="scene $(field scene), completed $(field completed) ($(field stop_reason))"
  figures="path $(field path_length_m) m, flight $(field flight_time_s) s, images $(field images), coverage $(field coverage), planning cycles $(field planning_cycles), collisions $(field collisions)"
  [[ -n "$scene" ]] || scene=$(field scene | tr -d '"')
  recon="not scored"
  if [[ "${PREDRECON_MISSION_SMOKE:-0}" != 1 && "${PREDRECON_MISSION_RECON:-1}" != 0 ]]; then
    echo "[mission] scoring the reconstruction: predrecon-eval-recon (400 images, scale 0.5)"
    if "$BIN/predrecon-eval-recon" "--dataset=$out" "--scene=$scene" "--out=$out/recon" "--report=$report" \
         --max_images=400 --scale=0.5 --threads=2 >"$out/recon.log" 2>&1; then
      recon=$(grep -m1 '^precision' "$out/recon.log")
    else
      recon="predrecon-eval-recon failed (see $out/recon.log)"
    fi
  fi
  end=$(date +%s)
  echo "[mission] summary: $summary"
  echo "[mission]   $figures"
  echo "[mission]   reconstruction: $recon"
  echo "[mission]   wall time $((end - start)) s on $(nproc) cores (load average $(cut -d' ' -f1-3 /proc/loadavg))"
  echo "[mission] outputs: $out (report.json, images/, colmap/, manifest.csv, pictures/, recon/, mission.prmission)"
  exit 0
fi

echo "[mission] predrecon-fly is not built; running what exists: the server, its health and its API."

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
