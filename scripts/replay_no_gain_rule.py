#!/usr/bin/env python3
"""Replays the planner's no-gain rule with other windows on recorded flights.

A coverage mission ends COMPLETE after kCoverageTimeWithoutGain_s (120 s) of
flight without a map coverage gain (planner_service/hierarchical_planner.cc,
MissionState.coverage_gain_time_s). The flight before the rule fires does not
depend on the window, so a shorter window W ends each recorded flight at its
first plan with time_s - coverage_gain_time_s >= W; this prints the path and
ground-truth coverage (coverage_timeline.csv) there, per flight and on
average. Usage (python3 with python3-protobuf; `make` builds the modules):

  PYTHONPATH=build/python:python python3 scripts/replay_no_gain_rule.py \
      --windows=30,60,90,120 out/bench/village_house/ours/seed0 ...

Each argument is a predrecon-fly output folder (mission.prmission and
coverage_timeline.csv); folders without them are skipped.
"""

import argparse
import csv
import os
import sys

from predrecon import recorded_mission


def timeline(folder):
    with open(os.path.join(folder, "coverage_timeline.csv")) as f:
        return [(float(r["time_s"]), float(r["path_length_m"]), float(r["coverage"])) for r in csv.DictReader(f)]


def at(rows, t):
    """The last timeline row at or before mission time t."""
    best = rows[0]
    for r in rows:
        if r[0] <= t + 1e-9:
            best = r
    return best


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--windows", default="30,60,90,120", help="windows to replay, seconds, comma-separated")
    parser.add_argument("folders", nargs="+")
    args = parser.parse_args()
    windows = [float(w) for w in args.windows.split(",")]
    totals = {w: [0.0, 0.0, 0] for w in windows}
    for folder in args.folders:
        record = os.path.join(folder, "mission.prmission")
        if not (os.path.exists(record) and os.path.exists(os.path.join(folder, "coverage_timeline.csv"))):
            print(f"{folder}: no recording or timeline, skipped", file=sys.stderr)
            continue
        cycles = recorded_mission.read(record).cycles
        rows = timeline(folder)
        end = rows[-1]
        line = f"{folder}: flown {end[1]:.1f} m / {100 * end[2]:.1f} %"
        for w in windows:
            stop = next((c.time_s for c in cycles
                         if c.plan_response.state.coverage_gain_time_s > 0
                         and c.time_s - c.plan_response.state.coverage_gain_time_s >= w), None)
            r = end if stop is None else at(rows, stop)
            line += f" | {w:g} s: {r[1]:.1f} m / {100 * r[2]:.1f} %"
            totals[w][0] += r[1]
            totals[w][1] += r[2]
            totals[w][2] += 1
        print(line)
    for w in windows:
        path, coverage, n = totals[w]
        if n:
            print(f"{w:g} s: mean {path / n:.1f} m / {100 * coverage / n:.2f} % over {n} flights")


if __name__ == "__main__":
    main()
