#!/usr/bin/env bash
# Flies the same scenes with several variants of predrecon-fly, two flights at
# a time, and prints each flight's path, coverage and stop (the A/B runs of
# docs/planner.md).
#
#   SCENES="village_house@-90 seed:1@-90 ../shared/data/buildings/X.obj@-90" \
#     scripts/ab_flights.sh OUT "NAME=ENV=VALUE|FLAGS" ...
#
# Each variant is NAME=ENV=VALUE|FLAGS: an environment assignment (X=1 for
# none) and predrecon-fly flags (e.g. "--planner_params=min_prediction_confidence:0.5").
# Flights go to OUT/NAME/SCENE_AZIMUTH; BIN (build/bin) picks the binary, JOBS (2)
# the flights at once.
set -euo pipefail
root=${1:?usage: SCENES="scene@azimuth ..." $0 OUT "NAME=ENV=VALUE|FLAGS" ...}
shift
bin=${BIN:-build/bin}
jobs=()
for variant in "$@"; do
  name=${variant%%=*}; rest=${variant#*=}; envs=${rest%%|*}; args=${rest#*|}
  for sc in ${SCENES:?set SCENES}; do
    scene=${sc%@*}; az=${sc##*@}
    b=$(basename "$scene" .obj); d="$root/$name/${b//:/_}_$az"
    jobs+=("mkdir -p $d && env $envs $bin/predrecon-fly --scene=$scene --start_azimuth_deg=$az --out=$d --pictures=false $args > $d.log 2>&1")
  done
done
printf '%s\n' "${jobs[@]}" | xargs -P "${JOBS:-2}" -d '\n' -I{} bash -c "{}"
for variant in "$@"; do
  name=${variant%%=*}
  echo "== $name"
  for r in "$root/$name"/*/report.json; do
    python3 - "$r" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
s = d.get('path_shape')
shape = f"  turns {s['turns']:4.1f}  reversals {s['vertical_reversals']:3d} up/down {s['angular_reversals']:3d} round" if s else ""
print(f"{sys.argv[1].rsplit('/', 2)[-2]:32s} path {d['path_length_m']:7.1f} m  time {d['flight_time_s']:6.1f} s  "
      f"coverage {100 * d['coverage']:5.1f} %  collisions {d.get('collisions')}{shape}  {d.get('stop_reason', '')[:60]}")
PY
  done
done
