#!/usr/bin/env bash
# Short-clip scores for the selection rule in BENCHMARKS.md ("Short clips"): each model on S11,
# 256 windows per action, seeing only the last N of each window's 50 observed frames, with the
# mirror averaging its file says. One line per model and N: the six-horizon mean of the
# 15-action average, then the six entries (80 ... 1000 ms).
#   bash experiments/score_short_clips.sh "12 25 50" MODEL.npz [MODEL.npz ...]
set -euo pipefail
cd "$(dirname "$0")/.."
LENGTHS="$1"; shift
for n in $LENGTHS; do
  .venv/bin/python -m model.report --dataset h36m --data-dir ../shared/data --windows 256 --observed "$n" \
      --no-baselines "$@" | awk -v n="$n" '/^\*\*Averages/ {on = 1} on && /^\| / && !/predictor|---/ {
        split($0, f, "|"); s = 0; row = ""
        for (i = 3; i <= 8; i++) { s += f[i]; row = row sprintf(" %6.3f", f[i]) }
        printf "%-48s observed %2d  mean %.3f %s\n", f[2], n, s / 6, row }'
done
