#!/usr/bin/env bash
# ctest colmap_triangulation (issue 16, "COLMAP for real"): runs Debian's
# COLMAP on the COLMAP text model of a small mission (the small_mission
# fixture: images/ and colmap/ written by predrecon-fly) through
# scripts/colmap_sparse.sh — SIFT on the CPU, exhaustive matching,
# point_triangulator with the mission's known poses — and checks that every
# image registers: each image of the mission's images.txt is in the
# triangulated model with at least MIN_OBS triangulated observations, and the
# mean reprojection error is under 1 px (a wrong pose convention in
# client/colmap.cc triangulates nothing or with errors of many pixels).
# Exit 77 (ctest SKIP_RETURN_CODE) when colmap is not installed.
#
#   colmap_triangulation_test.sh SOURCE_DIR DATASET WORK [MIN_OBS=30]
set -uo pipefail
src=$1 dataset=$2 work=$3 min_obs=${4:-30}
COLMAP=${COLMAP:-colmap}
if ! command -v "$COLMAP" >/dev/null 2>&1; then
  echo "SKIP: colmap is not installed (scripts/install_deps.sh --with=colmap installs Debian's COLMAP 3.8)"
  exit 77
fi
[[ -f "$dataset/colmap/images.txt" ]] || { echo "FAIL: no $dataset/colmap/images.txt (the small_mission fixture)"; exit 1; }
rm -rf "$work"
bash "$src/scripts/colmap_sparse.sh" "$dataset" "$work" --threads=2
rc=$?
[[ $rc -eq 0 ]] || { echo "FAIL: colmap_sparse.sh exited $rc"; exit 1; }

python3 - "$dataset/colmap/images.txt" "$work/triangulated/text/images.txt" "$work/triangulated/text/points3D.txt" \
  "$min_obs" <<'PY'
import sys
posed_path, model_path, points_path, min_obs = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])

def image_lines(path):
    lines = [l.rstrip("\n") for l in open(path) if not l.startswith("#")]
    # Each image: a pose line (10+ fields) and a POINTS2D line (maybe empty).
    out = []
    i = 0
    while i < len(lines):
        parts = lines[i].split()
        if len(parts) >= 10:
            out.append((parts, lines[i + 1].split() if i + 1 < len(lines) else []))
            i += 2
        else:
            i += 1
    return out

posed = [p[9] for p, _ in image_lines(posed_path)]
model = {p[9]: sum(1 for k in range(2, len(pts), 3) if pts[k] != "-1") for p, pts in image_lines(model_path)}
errors = [float(l.split()[7]) for l in open(points_path) if l.strip() and not l.startswith("#")]
fail = False
missing = [n for n in posed if n not in model]
weak = [(n, model[n]) for n in posed if n in model and model[n] < min_obs]
print(f"{len(posed)} posed images, {len(model)} in the triangulated model, {len(errors)} 3-D points")
if not posed:
    print("FAIL: the mission posed no images"); fail = True
if missing:
    print(f"FAIL: {len(missing)} images missing from the model, e.g. {missing[:3]}"); fail = True
if weak:
    print(f"FAIL: {len(weak)} images with fewer than {min_obs} triangulated observations: {weak[:5]}"); fail = True
if model:
    obs = sorted(model.values())
    print(f"triangulated observations per image: min {obs[0]}, median {obs[len(obs) // 2]}, max {obs[-1]}")
if not errors:
    print("FAIL: nothing triangulated"); fail = True
else:
    mean = sum(errors) / len(errors)
    print(f"mean reprojection error {mean:.3f} px")
    if mean >= 1.0:
        print("FAIL: mean reprojection error >= 1 px: the poses do not fit the images"); fail = True
if not fail:
    print(f"ok: every one of the {len(posed)} images registers (>= {min_obs} triangulated observations each)")
sys.exit(1 if fail else 0)
PY
