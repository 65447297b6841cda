#!/usr/bin/env bash
# Mirrored training data against none: two continuations of the same model, identical except for
# --mirror, run side by side with 1 thread each (on 2 cores two 1-thread runs give more
# iterations in total than one 2-thread run), exports kept every 1000 iterations:
#   bash experiments/mirror_ablation.sh [OUT_DIR] [INIT_MODEL] [ITERATIONS] [MINUTES]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-runs/mirror}"; INIT="${2:-pvred_blender/models/h36m.npz}"; ITERS="${3:-14000}"; MIN="${4:-112}"
mkdir -p "$OUT"
COMMON=(--dataset h36m --data-dir ../shared/data --init "$INIT" --hidden-size 256 --lr 5e-4 --lr-final 1e-5
        --iterations "$ITERS" --loss qt_l1_sign --predicted 25 --predicted-long 100 --long-every 3 --clip-grad 1.0
        --val-every 1000 --keep-exports --checkpoint-every 500 --max-minutes "$MIN" --threads 1 --seed 5)
for v in mirror plain; do
  flag=--no-mirror; [ "$v" = mirror ] && flag=--mirror
  nice .venv/bin/python -m model.train "${COMMON[@]}" $flag --out "$OUT/$v.npz" --checkpoint "$OUT/$v.ckpt" \
      --log "$OUT/$v.jsonl" > "$OUT/$v.out" 2>&1 &
done
wait
echo "done: $OUT/mirror.npz $OUT/plain.npz (and their _it<N>.npz exports)"
