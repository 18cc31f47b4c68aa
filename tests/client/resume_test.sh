#!/usr/bin/env bash
# predrecon-fly --resume (issue 15, item 3): a box-house mission is killed
# with SIGKILL once it has taken 20 images, then resumed in the same folder.
# The resumed mission ends normally, and the dataset holds every image taken
# before the kill, once, in the same rows, plus the later ones, with a COLMAP
# model that lists each image once.
#   resume_test.sh FLY WORK_DIR
set -euo pipefail
FLY=$1
OUT=$2/resume_mission
rm -rf "$OUT"
FLAGS=(--scene=box_house --max_flight_time_s=50 --image_width=320 --image_height=180 --capture_period_s=1.0
       --coverage_density=4 --pictures=false --prediction_every=0 --progress_period_s=0)
fail() { echo "FAIL: $*"; exit 1; }

"$FLY" "${FLAGS[@]}" --out="$OUT" > "$OUT.first.log" 2>&1 &
pid=$!
for _ in $(seq 1 600); do
  rows=0; [ -f "$OUT/manifest.csv" ] && rows=$(($(wc -l < "$OUT/manifest.csv") - 1))
  [ "$rows" -ge 20 ] && break
  kill -0 $pid 2>/dev/null || fail "the first run ended before 20 images: $(tail -3 "$OUT.first.log")"
  sleep 0.1
done
kill -KILL $pid
wait $pid 2>/dev/null || true
[ ! -f "$OUT/report.json" ] || fail "the first run finished before it was killed"
# What the killed run had written, whole rows only (a last row without its
# newline was cut short by the kill).
before=$(mktemp)
awk 'NR > 1' "$OUT/manifest.csv" > "$before"
if [ -n "$(tail -c1 "$OUT/manifest.csv")" ]; then sed -i '$d' "$before"; fi
killed_rows=$(wc -l < "$before")
echo "killed after $killed_rows images"

"$FLY" "${FLAGS[@]}" --resume="$OUT" > "$OUT.resumed.log" 2>&1 || fail "the resumed run failed: $(tail -5 "$OUT.resumed.log")"
grep -q "resuming the mission in $OUT" "$OUT.resumed.log" || fail "no resume line in the log"
grep -q '"resumes": 1' "$OUT/report.json" || fail "report.json does not count the resume"
grep -q '"collisions": 0' "$OUT/report.json" || fail "collisions in report.json"

# Every image before the kill, once, in the same rows (a torn last row may go).
full=$(awk 'NR > 1' "$OUT/manifest.csv")
total=$(echo "$full" | wc -l)
[ "$total" -gt "$killed_rows" ] || fail "no image after the resume ($total rows)"
[ "$(echo "$full" | head -n "$killed_rows")" = "$(cat "$before")" ] || fail "the rows before the kill changed"
ids=$(echo "$full" | cut -d, -f1)
[ "$ids" = "$(seq 1 "$total")" ] || fail "image ids are not 1..$total"
for name in $(echo "$full" | cut -d, -f2); do
  [ -f "$OUT/images/$name" ] || fail "$name is in the manifest, not in images/"
done
[ "$(ls "$OUT/images" | grep -c '\.png$')" -eq "$total" ] || fail "images/ holds other than the manifest's $total images"
colmap=$(grep -c '\.png$' "$OUT/colmap/images.txt" || true)
[ "$colmap" -eq "$total" ] || fail "colmap/images.txt lists $colmap images, the manifest $total"
[ "$(grep '\.png$' "$OUT/colmap/images.txt" | awk '{print $NF}' | sort | uniq -d | wc -l)" -eq 0 ] ||
  fail "colmap/images.txt lists an image twice"
echo "ok: $killed_rows images before the kill, $total in all"
