#!/usr/bin/env bash
# Planner cost before and after a change, on the same recorded requests (docs/benchmarks.md, "The
# tail"): runs two predrecon-replan binaries one after the other, RUNS times, on each recording
# (--parallel=1, the first MAX_CYCLES requests), then prints the median over the runs of each
# stage's p50 / p95 as a Markdown table, and whether the two binaries' plans are the same
# (responses compared field for field, timings aside; needs build/python).
#   scripts/replan_ab.sh OLD_BIN NEW_BIN OUT RUNS MAX_CYCLES RECORDING...
# e.g. scripts/replan_ab.sh out/old/predrecon-replan build/bin/predrecon-replan out/ab 5 60 \
#        out/rec/palace/mission.prmission out/rec/village_house/mission.prmission
set -euo pipefail
if [ $# -lt 6 ]; then sed -n 2,9p "$0" >&2; exit 2; fi
old=$1; new=$2; out=$3; runs=$4; cycles=$5; shift 5
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
for r in $(seq 1 "$runs"); do
  k=0
  for rec in "$@"; do
    k=$((k + 1))
    for which in old new; do
      bin=$old; [ $which = new ] && bin=$new
      dir="$out/$which/$k/run$r"
      "$bin" --recording="$rec" --parallel=1 --max_cycles="$cycles" --out="$dir" > /dev/null 2>&1
      echo "[ab] run $r $rec $which: $(grep -m1 '^| total' "$dir/summary.md")" >&2
    done
  done
done
# Debian's python3 has the protobuf runtime the generated client needs.
py=python3; [ -x /usr/bin/python3 ] && py=/usr/bin/python3
PYTHONPATH=${PYTHONPATH:-build/python} "$py" - "$out" "$runs" "$@" <<'PY'
import re, statistics, sys
out, runs, recs = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
def stages(path):
    rows = {}
    for line in open(path):
        m = re.match(r'\| (\w+) \| ([\d.]+) \| ([\d.]+) \|', line)
        if m: rows[m.group(1)] = (float(m.group(2)), float(m.group(3)))
    return rows
med = {}
for k in range(1, len(recs) + 1):
    for w in ('old', 'new'):
        t = [stages(f'{out}/{w}/{k}/run{r}/summary.md') for r in range(1, runs + 1)]
        med[k, w] = {s: (statistics.median(x[s][0] for x in t), statistics.median(x[s][1] for x in t)) for s in t[0]}
names = list(med[1, 'old'])
print('| stage | ' + ' | '.join(f'{recs[k - 1]} {w} p50 / p95 (ms)' for k in range(1, len(recs) + 1) for w in ('old', 'new')) + ' |')
print('|---' * (1 + 2 * len(recs)) + '|')
for s in names:
    print(f'| {s} | ' + ' | '.join(f'{med[k, w][s][0]:.1f} / {med[k, w][s][1]:.1f}' for k in range(1, len(recs) + 1) for w in ('old', 'new')) + ' |')
try:
    from predrecon import recorded_mission as rm
except ImportError:
    print('(plans not compared: no predrecon Python client on PYTHONPATH)')
    sys.exit(0)
for k in range(1, len(recs) + 1):
    def plans(w):
        res = []
        for c in rm.read(f'{out}/{w}/{k}/run1/recording.pbrec').cycles:
            c.plan_response.ClearField('timings')
            res.append(c.plan_response.SerializeToString(deterministic=True))
        return res
    a, b = plans('old'), plans('new')
    differ = [i for i, (x, y) in enumerate(zip(a, b)) if x != y]
    print(f'{recs[k - 1]}: {len(differ)} of {len(a)} plans differ' + (f' (cycles {differ[:10]})' if differ else ''))
PY
