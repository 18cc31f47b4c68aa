"""Temporal stability of the surface prediction over a recorded mission.

Each planning cycle of a recording (.prmission, predrecon.recorded_mission)
holds the prediction the planner used: PlanRequest.predicted_surface, M_P =
the N_C points the SPM saw (the map's surface, resampled) followed by its fine
prediction (spm_service/inference_engine.h). Two consecutive cycles' fine
predictions should agree where the map did not change between them; this
module measures how much they do not, on cells of `cell_m` (0.5 m, the cells
the flight client compares predictions on):

  moved = 1 - |F1 & F2| / |F1 | F2|      (a Jaccard distance, 0: the same cells)

over the cells F1, F2 of the two fine predictions, leaving out the cells next
to where the map grew: a cell of the second input the first input did not
have, and its 26 neighbours. `all_moved` is the same over every cell.

  python3 -m predrecon.prediction_stability [--cell_m=0.5] RECORDING...

prints one line per recording (cycles compared, the median and p90 of
`moved`) and, with --cycles, one line per cycle pair.
"""

import argparse
import math
import struct
import sys

from predrecon import recorded_mission


def _cells(xyz_f32le, first, last, cell_m):
    """The cells of points [first, last) of a little-endian float32 xyz buffer."""
    count = len(xyz_f32le) // 12
    last = min(last, count)
    if last <= first:
        return set()
    v = struct.unpack_from("<%df" % (3 * (last - first)), xyz_f32le, 12 * first)
    return {(math.floor(v[i] / cell_m), math.floor(v[i + 1] / cell_m), math.floor(v[i + 2] / cell_m))
            for i in range(0, len(v), 3)}


def split_prediction(cloud, cell_m=0.5):
    """(input cells, fine-prediction cells) of a PointCloud holding M_P.

    M_P is the N_C input points followed by the fine prediction; the two
    halves have the same size with the engine's defaults. An odd count has
    no such split: ValueError."""
    count = len(cloud.xyz_f32le) // 12
    if count % 2:
        raise ValueError("predicted_surface has %d points, not input + fine prediction of equal size" % count)
    half = count // 2
    return _cells(cloud.xyz_f32le, 0, half, cell_m), _cells(cloud.xyz_f32le, half, count, cell_m)


def _moved(a, b):
    union = a | b
    return 1.0 - len(a & b) / len(union) if union else 0.0


def compare(first, second, cell_m=0.5):
    """`moved` and `all_moved` between two predicted_surface clouds (see above)."""
    in1, fine1 = split_prediction(first, cell_m)
    in2, fine2 = split_prediction(second, cell_m)
    grown = in2 - in1
    near = {(x + dx, y + dy, z + dz) for (x, y, z) in grown
            for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)}
    return {
        "moved": _moved(fine1 - near, fine2 - near),
        "all_moved": _moved(fine1, fine2),
        "cells": len(fine2),
        "cells_near_growth": len(fine2 & near),
    }


def stability(mission, cell_m=0.5):
    """One row per pair of consecutive cycles that both have a prediction."""
    rows = []
    previous = None
    for c in mission.cycles:
        cloud = c.plan_request.predicted_surface
        if not cloud.xyz_f32le:
            continue
        if previous is not None:
            row = compare(previous[1], cloud, cell_m)
            row["time_s"] = c.time_s
            row["dt_s"] = c.time_s - previous[0]
            rows.append(row)
        previous = (c.time_s, cloud)
    return rows


def _quantile(values, q):
    s = sorted(values)
    if not s:
        return float("nan")
    return s[min(len(s) - 1, int(q * len(s)))]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("recordings", nargs="+", help="recorded missions (.prmission)")
    parser.add_argument("--cell_m", type=float, default=0.5, help="cell size, metres (default 0.5)")
    parser.add_argument("--cycles", action="store_true", help="one line per pair of cycles too")
    args = parser.parse_args(argv)
    if not args.cell_m > 0:
        parser.error("--cell_m must be > 0")
    status = 0
    for path in args.recordings:
        try:
            rows = stability(recorded_mission.read(path), args.cell_m)
        except (OSError, recorded_mission.RecordedMissionError, ValueError) as e:
            print("%s: %s" % (path, e), file=sys.stderr)
            status = 1
            continue
        if args.cycles:
            for r in rows:
                print("  t %7.1f s (+%4.1f s): moved %5.1f %%, all %5.1f %%, %d cells (%d next to map growth)" % (
                    r["time_s"], r["dt_s"], 100 * r["moved"], 100 * r["all_moved"], r["cells"],
                    r["cells_near_growth"]))
        moved = [r["moved"] for r in rows]
        all_moved = [r["all_moved"] for r in rows]
        print("%s: %d pairs of cycles; moved where the map did not grow: median %.1f %%, p90 %.1f %%; "
              "everywhere: median %.1f %%" % (path, len(rows), 100 * _quantile(moved, 0.5),
                                               100 * _quantile(moved, 0.9), 100 * _quantile(all_moved, 0.5)))
    return status


if __name__ == "__main__":
    sys.exit(main())
