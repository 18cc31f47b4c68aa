#!/usr/bin/env bash
# COLMAP's sparse pipeline on the CPU over a mission dataset (issue 7), to
# show that its images register: SIFT features (no GPU), matching, then
# triangulation with the known poses from DATASET/colmap/ (COLMAP's "known
# camera poses" recipe), and a summary of the model. Debian's COLMAP 3.8 has
# no CUDA, so everything here runs on the CPU; COLMAP's dense MVS needs CUDA
# and is not run (predrecon-eval-recon does dense MVS on the CPU instead).
#
#   bash scripts/colmap_sparse.sh DATASET [OUT] [--sequential] [--mapper] [--threads=N] [--peak=T]
#
#   DATASET       a folder predrecon-fly wrote: images/*.png, colmap/{cameras,images,points3D}.txt
#   OUT           work folder (default DATASET/colmap_sparse): database.db, known_poses/,
#                 triangulated/ (binary and text), mapper/ when asked, summary.txt
#   --sequential  sequential_matcher (images in flight order, 20 neighbours) instead of
#                 exhaustive_matcher: exhaustive matching grows as N^2 (hours for 500 images on 2 cores)
#   --mapper      also run COLMAP's own incremental SfM (mapper) from scratch and report how many
#                 images it registers without the known poses
#   --threads=N   COLMAP threads (default: all cores)
#   --peak=T      SIFT peak threshold (default 0.002, COLMAP's own 0.0067: the simulator's smooth
#                 procedural textures and small images give few features at COLMAP's default)
#
# Exit status: 0 on success, 1 on an error, 2 on bad usage, 3 when colmap is not installed.
set -euo pipefail

usage() {
  sed -n '2,/^# Exit status/p' "$0" | sed 's/^# \{0,1\}//' >&2
  exit 2
}

dataset="" out="" matcher=exhaustive run_mapper=0 threads=-1 peak=0.002
for a in "$@"; do
  case "$a" in
    --sequential) matcher=sequential ;;
    --mapper) run_mapper=1 ;;
    --threads=*) threads="${a#--threads=}" ;;
    --peak=*) peak="${a#--peak=}" ;;
    -h|--help) usage ;;
    -*) echo "colmap_sparse: unknown option $a" >&2; usage ;;
    *) if [[ -z "$dataset" ]]; then dataset="$a"; elif [[ -z "$out" ]]; then out="$a"; else usage; fi ;;
  esac
done
[[ -n "$dataset" ]] || usage
out="${out:-$dataset/colmap_sparse}"

COLMAP="${COLMAP:-colmap}"
if ! command -v "$COLMAP" >/dev/null 2>&1; then
  cat >&2 <<EOF
colmap_sparse: COLMAP is not installed (no '$COLMAP' on PATH).
  Debian 12: sudo apt-get install colmap   (COLMAP 3.8, CPU only; about 8 MB to download,
  about 30 MB installed with its libraries when Qt 5 is already there)
  Or set COLMAP=/path/to/colmap.
EOF
  exit 3
fi

# Headless machines: COLMAP links Qt; its command-line tools need no display.
if [[ -z "${DISPLAY:-}" && -z "${QT_QPA_PLATFORM:-}" ]]; then export QT_QPA_PLATFORM=offscreen; fi

model_in="$dataset/colmap"
for f in "$model_in/cameras.txt" "$model_in/images.txt"; do
  if [[ ! -f "$f" ]]; then
    echo "colmap_sparse: no $f: DATASET must be a mission dataset (images/, colmap/)" >&2
    exit 1
  fi
done
if [[ ! -d "$dataset/images" ]]; then
  echo "colmap_sparse: no image folder $dataset/images" >&2
  exit 1
fi
command -v python3 >/dev/null 2>&1 || { echo "colmap_sparse: python3 is needed (sqlite3 module)" >&2; exit 1; }

# The one PINHOLE camera of the dataset.
read -r cam_model cam_w cam_h fx fy cx cy < <(awk '!/^#/ && NF >= 8 {print $2, $3, $4, $5, $6, $7, $8; exit}' "$model_in/cameras.txt")
if [[ "${cam_model:-}" != PINHOLE ]]; then
  echo "colmap_sparse: $model_in/cameras.txt: expected one PINHOLE camera, got '${cam_model:-nothing}'" >&2
  exit 1
fi
n_images=$(awk '!/^#/ && NF >= 10' "$model_in/images.txt" | wc -l)
echo "[colmap] $("$COLMAP" help 2>&1 | grep -m1 -i 'colmap' || echo colmap) | dataset $dataset: $n_images images, PINHOLE ${cam_w}x${cam_h}"
if [[ "$matcher" == exhaustive && "$n_images" -gt 300 ]]; then
  echo "[colmap] note: exhaustive matching of $n_images images is $((n_images * (n_images - 1) / 2)) pairs; consider --sequential" >&2
fi

mkdir -p "$out"
db="$out/database.db"
rm -f "$db"
log="$out/colmap.log"
: > "$log"
run() {
  echo "[colmap] $*"
  local t0=$SECONDS
  if ! "$COLMAP" "$@" >>"$log" 2>&1; then
    echo "colmap_sparse: '$COLMAP $1' failed; the end of $log:" >&2
    tail -n 20 "$log" >&2
    exit 1
  fi
  echo "[colmap]   $(( SECONDS - t0 )) s"
}

start=$SECONDS
run feature_extractor --database_path "$db" --image_path "$dataset/images" \
  --ImageReader.camera_model PINHOLE --ImageReader.single_camera 1 \
  --ImageReader.camera_params "$fx,$fy,$cx,$cy" \
  --SiftExtraction.use_gpu 0 --SiftExtraction.num_threads "$threads" --SiftExtraction.peak_threshold "$peak"
if [[ "$matcher" == exhaustive ]]; then
  run exhaustive_matcher --database_path "$db" --SiftMatching.use_gpu 0 --SiftMatching.num_threads "$threads"
else
  run sequential_matcher --database_path "$db" --SiftMatching.use_gpu 0 --SiftMatching.num_threads "$threads" \
    --SequentialMatching.overlap 20
fi

# The known poses, renumbered to the database's camera and image ids
# (matched by file name), as point_triangulator requires.
known="$out/known_poses"
mkdir -p "$known"
python3 - "$db" "$model_in" "$known" <<'PY'
import sqlite3, sys
db, model_in, known = sys.argv[1:4]
con = sqlite3.connect(db)
ids = {name: (image_id, camera_id) for image_id, name, camera_id in con.execute("SELECT image_id, name, camera_id FROM images")}
cam_ids = sorted({c for _, c in ids.values()})
if len(cam_ids) != 1:
    sys.exit(f"colmap_sparse: expected one camera in the database, found {len(cam_ids)}")
with open(f"{model_in}/cameras.txt") as f:
    cam = next(l.split() for l in f if l.strip() and not l.startswith("#"))
with open(f"{known}/cameras.txt", "w") as f:
    f.write(" ".join([str(cam_ids[0])] + cam[1:]) + "\n")
written, missing = 0, []
with open(f"{model_in}/images.txt") as f, open(f"{known}/images.txt", "w") as out:
    lines = [l for l in f if not l.startswith("#")]
    i = 0
    while i < len(lines):
        parts = lines[i].split()
        i += 2  # the pose line and its (empty) POINTS2D line
        if len(parts) < 10:
            continue
        name = parts[9]
        if name not in ids:
            missing.append(name)
            continue
        image_id, camera_id = ids[name]
        out.write(" ".join([str(image_id)] + parts[1:8] + [str(camera_id), name]) + "\n\n")
        written += 1
open(f"{known}/points3D.txt", "w").close()
if missing:
    print(f"[colmap] warning: {len(missing)} posed images have no features in the database, e.g. {missing[0]}")
print(f"[colmap] known poses for {written} images")
PY

tri="$out/triangulated"
mkdir -p "$tri" "$tri/text"
run point_triangulator --database_path "$db" --image_path "$dataset/images" \
  --input_path "$known" --output_path "$tri" --Mapper.num_threads "$threads"
run model_converter --input_path "$tri" --output_path "$tri/text" --output_type TXT

summary="$out/summary.txt"
{
  echo "COLMAP sparse pipeline (CPU) on $dataset, $matcher matching"
  "$COLMAP" model_analyzer --path "$tri" 2>&1 | sed -n 's/^.*\] //p; /^[A-Z]/p' | grep -v '^$' | sort -u || true
  python3 - "$tri/text/images.txt" "$n_images" <<'PY'
import sys
path, n = sys.argv[1], int(sys.argv[2])
lines = [l for l in open(path) if not l.startswith("#")]
obs = []
for i in range(0, len(lines) - 1, 2):
    pts = lines[i + 1].split()
    obs.append(sum(1 for k in range(2, len(pts), 3) if pts[k] != "-1"))
good = sum(1 for o in obs if o >= 30)
print(f"images with >= 30 triangulated observations: {good} of {n} ({100.0 * good / max(n, 1):.1f} %)")
if obs:
    s = sorted(obs)
    print(f"triangulated observations per image: min {s[0]}, median {s[len(s) // 2]}, max {s[-1]}")
PY
} | tee "$summary"

if [[ "$run_mapper" == 1 ]]; then
  mapped="$out/mapper"
  mkdir -p "$mapped"
  # Small images give few matches: lower the initial-pair and registration inlier counts
  # (COLMAP's 100 and 30). A mapper that finds no initial pair registers nothing; not an error here.
  echo "[colmap] mapper (incremental SfM without the known poses)"
  t0=$SECONDS
  if ! "$COLMAP" mapper --database_path "$db" --image_path "$dataset/images" --output_path "$mapped" \
      --Mapper.num_threads "$threads" --Mapper.ba_refine_focal_length 0 --Mapper.ba_refine_principal_point 0 \
      --Mapper.init_min_num_inliers 30 --Mapper.abs_pose_min_num_inliers 15 >>"$log" 2>&1; then
    echo "[colmap]   mapper built no model: $(grep -m1 -E 'No good initial image pair|ERROR' "$log" | sed 's/^ *//')"
  fi
  echo "[colmap]   $(( SECONDS - t0 )) s"
  best=0
  for m in "$mapped"/*/; do
    [[ -f "$m/images.bin" ]] || continue
    r=$("$COLMAP" model_analyzer --path "$m" 2>&1 | sed -n 's/.*Registered images: *\([0-9]*\).*/\1/p' | head -n 1)
    echo "mapper model $m: ${r:-?} registered images" | tee -a "$summary"
    [[ -n "$r" && "$r" -gt "$best" ]] && best=$r
  done
  echo "mapper (no known poses): largest model registers $best of $n_images images" | tee -a "$summary"
fi
echo "[colmap] done in $(( SECONDS - start )) s; summary in $summary, log in $log"
