#!/usr/bin/env bash
# PointRay (foresee-ray) next to OctoMap's insertPointCloud on the same lidar frames, in one run
# (a benchmark, not a test; CI does not run it). See README.md.
#
#   scripts/octomap_bench/run.sh [--run-dir DIR --map MAP.ply] [--frames N|all] [--res 0.03,0.05,0.1]
#                                [--max-range 30] [--repeats R] [--octomap-repeats R] [--work DIR]
#                                [--discretize]
#
# Defaults: the first 20 frames (OctoMap at 3 cm takes ~5 s a frame), PointRay best of 3 passes,
# OctoMap 1 pass per resolution, max range 30 m (the simulated lidar's own maximum).
# Without --run-dir it records a 10 s Atrium crowd session (`foresee sim record`) and builds its
# map from the ground-truth poses (`foresee slam --mode map`) in the work folder first
# (default ${TMPDIR:-/tmp}/octomap_bench). Installs liboctomap-dev and g++ with apt-get when
# missing. PointRay runs with 1 and 2 rayon threads; OctoMap on one thread (Debian's library is
# built without OpenMP and the harness is compiled without -fopenmp).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
work="${TMPDIR:-/tmp}/octomap_bench"
run_dir="" map="" frames="20" res="0.03,0.05,0.1" max_range="30" repeats="3" octo_repeats="1" discretize=""
while [ $# -gt 0 ]; do
    case "$1" in
        --run-dir) run_dir="$2"; shift 2 ;;
        --map) map="$2"; shift 2 ;;
        --frames) frames="$2"; shift 2 ;;
        --res) res="$2"; shift 2 ;;
        --max-range) max_range="$2"; shift 2 ;;
        --repeats) repeats="$2"; shift 2 ;;
        --octomap-repeats) octo_repeats="$2"; shift 2 ;;
        --work) work="$2"; shift 2 ;;
        --discretize) discretize="--discretize"; shift ;;
        -h|--help) sed -n 2,16p "$0"; exit 0 ;;
        *) echo "unknown argument: $1" >&2; exit 2 ;;
    esac
done
mkdir -p "$work"

# (1) OctoMap and a C++ compiler.
if [ ! -f /usr/include/octomap/octomap.h ] || ! command -v g++ > /dev/null; then
    sudo=""
    if [ "$(id -u)" != 0 ]; then sudo="sudo"; fi
    echo "installing liboctomap-dev g++ ..." >&2
    $sudo apt-get install -y --no-install-recommends liboctomap-dev g++ \
        || { $sudo apt-get update && $sudo apt-get install -y --no-install-recommends liboctomap-dev g++; }
fi
octomap_version="$(dpkg-query -W -f='${Version}' liboctomap-dev 2> /dev/null || echo unknown)"

# (2) The harness.
harness="$work/octomap_harness"
if [ ! -x "$harness" ] || [ "$here/octomap_harness.cpp" -nt "$harness" ]; then
    g++ -O3 -march=native -DNDEBUG -std=c++17 -Wall -Wextra -o "$harness" "$here/octomap_harness.cpp" \
        -loctomap -loctomath
fi

# (3) Data: a recorded session and its map, unless given.
(cd "$repo" && cargo build --release --quiet -p foresee-ray --example octomap_compare)
if [ -z "$run_dir" ]; then
    bin="$repo/target/release/foresee"
    [ -x "$bin" ] || (cd "$repo" && cargo build --release --quiet -p foresee)
    if [ ! -d "$work/data/runs/s1/velodyne_frames" ]; then
        "$bin" sim record --world atrium --duration 10 --out "$work/data" --name s1 --quiet
    fi
    if [ ! -f "$work/map/map_update_0001.ply" ]; then
        "$bin" slam "$work/data" s1 --mode map --out "$work/map" > "$work/slam.log"
    fi
    run_dir="$work/data/runs/s1"
    map="$work/map/map_update_0001.ply"
fi
[ -n "$map" ] || { echo "--run-dir needs --map" >&2; exit 2; }

# (4) PointRay (also exports the frames in the world frame for the harness), then OctoMap.
log="$work/results.log"
frame_args=()
if [ "$frames" != all ]; then frame_args=(--frames "$frames"); fi
"$repo/target/release/examples/octomap_compare" "$run_dir" "$map" "${frame_args[@]}" --threads 1,2 \
    --repeats "$repeats" --export "$work/frames.bin" | tee "$log"
"$harness" "$work/frames.bin" --res "$res" --max-range "$max_range" --repeats "$octo_repeats" $discretize | tee -a "$log"

# (5) The table.
echo
echo "OctoMap $octomap_version (Debian liboctomap-dev); $(nproc) cores: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')"
awk -v maxr="$max_range" '
    function kv(key,   i, p) { for (i = 1; i <= NF; i++) { split($i, p, "="); if (p[1] == key) return p[2] } return "" }
    /^RESULT pointray/ {
        n++; name[n] = "PointRay (3 cm map voxels)"; thr[n] = kv("threads"); fr[n] = kv("frames")
        pts[n] = kv("points"); sec[n] = kv("seconds"); pps[n] = kv("pps")
        if (thr[n] == 1) pr1 = pps[n]; if (thr[n] == 2) pr2 = pps[n]
    }
    /^RESULT octomap/ {
        n++; name[n] = "OctoMap insertPointCloud res " kv("res") " m, max range " kv("max_range") " m"
        thr[n] = kv("threads"); fr[n] = kv("frames"); pts[n] = kv("points"); sec[n] = kv("seconds"); pps[n] = kv("pps")
        oct[n] = 1
    }
    END {
        printf "%-52s %7s %6s %9s %9s %10s %14s %14s\n", "method", "threads", "frames", "points", "seconds", "M points/s", "PointRay1t/this", "PointRay2t/this"
        for (i = 1; i <= n; i++) {
            r1 = oct[i] ? sprintf("%.1fx", pr1 / pps[i]) : "-"
            r2 = oct[i] ? sprintf("%.1fx", pr2 / pps[i]) : "-"
            printf "%-52s %7s %6s %9s %9.2f %10.3f %14s %14s\n", name[i], thr[i], fr[i], pts[i], sec[i], pps[i] / 1e6, r1, r2
        }
    }' "$log" | tee "$work/table.txt"
echo "(times: only PointRay::update / OcTree::insertPointCloud, frames preloaded; log: $log)"
