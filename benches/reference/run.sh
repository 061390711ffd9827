#!/usr/bin/env bash
# The detector against PCL 1.13's first stages, side by side on one pinned
# core (issue #14's comparison): PCL's integral-image normals, region growing
# and organized edges (pcl_first_stages.cpp) against `edgegrasp detect` on
# the same organized clouds, each run REPEAT times, medians (or, with
# STAT=min, minima) printed.
#
# usage: benches/reference/run.sh [REAL_DATA_DIR] (default tests/data/real)
# needs: libpcl-dev (Debian 12: PCL 1.13), g++, pkg-config, python3 with numpy
# and Pillow, and a release build (cargo build --release).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
data="${1:-$root/tests/data/real}"
repeat="${REPEAT:-5}"
core="${CORE:-0}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

for f in "$data/pcl/milk_cartoon_all_small_clorox.pcd" "$data/ucn/000000-color.png"; do
  [ -e "$f" ] || { echo "run.sh: $f: not found (give the real-data folder)" >&2; exit 2; }
done
pkgs="pcl_common pcl_io pcl_features pcl_segmentation pcl_search pcl_kdtree"
case "$(pkg-config --modversion pcl_common 2>/dev/null)" in
  1.13*) ;;
  *) echo "run.sh: PCL 1.13 not found (apt-get install libpcl-dev)" >&2; exit 2 ;;
esac
g++ -O2 -std=c++17 "$here/pcl_first_stages.cpp" -o "$work/pcl_first_stages" \
  $(pkg-config --cflags --libs $pkgs) -lboost_system
edgegrasp="$root/target/release/edgegrasp"
[ -x "$edgegrasp" ] || { echo "run.sh: build edgegrasp first (cargo build --release)" >&2; exit 2; }

cp "$data/pcl/milk_cartoon_all_small_clorox.pcd" "$work/pcl_milk.pcd"
python3 "$here/ucn_to_pcd.py" "$data/ucn/000000-color.png" "$data/ucn/000000-depth.png" \
  "$data/ucn/camera_params.json" "$work/ucn_000000.pcd"

# STAT=min takes each side's fastest run instead of its median: on a machine
# shared with others, the run least disturbed.
case "${STAT:-median}" in
  median) stat() { sort -n | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; } ;;
  min) stat() { sort -n | head -n 1; } ;;
  *) echo "run.sh: STAT must be median or min" >&2; exit 2 ;;
esac

printf '%-12s %-8s %10s %10s %10s %10s\n' frame side normals segments edges total
for frame in pcl_milk ucn_000000; do
  : > "$work/pcl.txt"; : > "$work/eg.txt"
  for _ in $(seq "$repeat"); do
    # Alternate the two sides, so that drift in the machine's speed hits both.
    taskset -c "$core" "$work/pcl_first_stages" "$work/$frame.pcd" >> "$work/pcl.txt"
    taskset -c "$core" "$edgegrasp" detect --pcd "$work/$frame.pcd" --out "$work/out" > /dev/null
    python3 -c "import json; print(json.dumps(json.load(open('$work/out/timings.json'))))" >> "$work/eg.txt"
  done
  for side in pcl eg; do
    case $side in
      pcl) keys="normals_ms region_growing_ms edges_ms total_ms" ;;
      eg) keys="cloud_ms segments_ms edges_ms total_ms" ;;
    esac
    row=()
    for k in $keys; do
      row+=("$(python3 -c "import json,sys
for l in open(sys.argv[1]): print(json.loads(l)[sys.argv[2]])" "$work/$side.txt" "$k" | stat)")
    done
    printf '%-12s %-8s %10.1f %10.1f %10.1f %10.1f\n' "$frame" "$side" "${row[@]}"
    if [ "$side" = pcl ]; then pcl_row=("${row[@]}"); else eg_row=("${row[@]}"); fi
  done
  # PCL's time over edgegrasp's, stage by stage: how many times faster.
  ratio=()
  for k in 0 1 2 3; do
    ratio+=("$(awk -v a="${pcl_row[$k]}" -v b="${eg_row[$k]}" 'BEGIN { print a / b }')")
  done
  printf '%-12s %-8s %9.1fx %9.1fx %9.1fx %9.1fx\n' "$frame" "ratio" "${ratio[@]}"
done
