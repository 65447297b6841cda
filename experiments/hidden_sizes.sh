#!/usr/bin/env bash
# Validation error against wall-clock for hidden 256 / 512 / 1024 (Human3.6M, S11), one run after
# the other with 2 threads, the same budget each, so the curves are comparable in wall-clock time:
#   bash experiments/hidden_sizes.sh [OUT_DIR] [MINUTES]
# Each run's cosine schedule is sized to end near the budget (iterations from the measured s/it).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-runs/hidden}"; MIN="${2:-12}"
mkdir -p "$OUT"
COMMON=(--dataset h36m --data-dir ../shared/data --loss qt_l1_sign --predicted 25 --predicted-long 100
        --long-every 2 --clip-grad 1.0 --lr-final 1e-4 --threads 2 --seed 3 --max-minutes "$MIN")
# size  lr     iterations-per-12-min  validate-every
for spec in "256 2e-3 2400 300" "512 1e-3 1000 125" "1024 1e-3 380 50"; do
  read -r size lr iters every <<<"$spec"
  iters=$(( iters * ${MIN%.*} / 12 ))
  nice -n 5 .venv/bin/python -W ignore -m model.train "${COMMON[@]}" --hidden-size "$size" --lr "$lr" \
      --iterations "$iters" --val-every "$every" --out "$OUT/h$size.npz" --log "$OUT/h$size.jsonl" \
      > "$OUT/h$size.out" 2>&1
  echo "done hidden $size"
done
