#!/usr/bin/env bash
# Rebuilds the shipped `cpu` network from nothing: records the Atrium sessions, builds the
# annotation map, annotates, trains and evaluates. Every step is resumable: run it again after
# an interruption and it goes on where it stopped.
#
#   models/cpu/reproduce.sh [WORKDIR]        (default: out/models-cpu)
#
# About 25 min of recording and annotation and 2.5 h of training on 2 cores.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
work="${1:-$repo/out/models-cpu}"
root="$work/data"
foresee="${FORESEE:-$repo/target/release/foresee}"
[ -x "$foresee" ] || (cd "$repo" && cargo build --release -p foresee)

# 1. sessions: the mapping session, two refinement sessions (furniture moved), 20 crowd
#    sessions (Flow2) for training and validation, one of a seed never trained on for the test
"$foresee" sim record --world atrium --seed 1 --duration 120 --kind mapping --out "$root" --quiet
for s in 101 102; do
  "$foresee" sim record --world atrium --seed $s --duration 60 --kind refine --out "$root" --quiet
done
for s in $(seq 201 220) 299; do
  "$foresee" sim record --world atrium --seed $s --duration 100 --kind crowd --out "$root" --quiet
done

# 2. the annotation map and the labels (PointRay on every other frame)
"$foresee" map build "$root" --mapping 2025-01-01_01-00-00 \
  --refine 2025-01-05_05-10-00,2025-01-05_06-10-00 --map-name annotation_map --ray-every 2 --quiet
"$foresee" annotate "$root" --map annotation_map --config "$here/annotate.toml" --quiet

# 3. training, in two runs: 19 sessions, validation on seed 204's session; the test session
#    (seed 299) is never seen. The first run: 24 × 500 one-frame steps (learning rate 0.01,
#    ×0.93 an epoch); the second starts from its weights with a new schedule (0.005, ×0.95 an
#    epoch) and another sampler seed, 32 × 500 steps
train=$(cat "$here/train_sessions.txt")
resume=()
[ -f "$work/train/train_state.json" ] && resume=(--resume)
"$foresee" train "$root" --config "$here/train_config_1.toml" --sessions "$train" \
  --val-sessions 2025-01-09_12-20-00 --out "$work/train" --quiet "${resume[@]}"
resume=(--init "$work/train")
[ -f "$work/train2/train_state.json" ] && resume=(--resume)
"$foresee" train "$root" --config "$here/train_config.toml" --sessions "$train" \
  --val-sessions 2025-01-09_12-20-00 --out "$work/train2" --quiet "${resume[@]}"

# 4. the evaluation table (standard and original-code AP) on the test session
"$foresee" eval sogm "$root" --checkpoint "$work/train2" --sessions 2025-01-13_11-20-00 --every 5 \
  --quiet | tee "$work/eval_test.txt"
