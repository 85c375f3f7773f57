#!/usr/bin/env bash
# KISS-ICP next to foresee's PointMap SLAM on one recorded session (a benchmark, not a test).
#
#   scripts/kiss_icp_bench/run.sh [ROOT SESSION]
#
# Without arguments it records a 60 s Atrium mapping session into /tmp/kiss_bench first.
# Creates its own venv (scripts/kiss_icp_bench/.venv) with kiss-icp and numpy. Both methods
# run on one thread (RAYON_NUM_THREADS=1, KISS-ICP max_num_threads=1).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
venv="$here/.venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet kiss-icp numpy
fi
(cd "$repo" && cargo build --release -p foresee --quiet)
bin="$repo/target/release/foresee"
if [ $# -ge 2 ]; then
    root="$1"; session="$2"; shift 2
else
    root=/tmp/kiss_bench
    session=$("$bin" sim record --world atrium --seed 7 --duration 60 --kind mapping --out "$root" --quiet --json \
        | "$venv/bin/python" -c 'import json,sys; print(json.load(sys.stdin)["session"])')
fi
exec "$venv/bin/python" "$here/bench.py" --foresee "$bin" "$root" "$session" "$@"
