#!/usr/bin/env bash
# The velocity reparametrisation against none, from scratch: two hidden-256 Human3.6M runs side by
# side (1 thread each), identical except --velocity-input-scale 50 --velocity-output-scale 0.02,
# exports kept at every validation:
#   bash experiments/velocity_scale_ablation.sh [OUT_DIR] [MINUTES]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-runs/vscale}"; MIN="${2:-12}"
mkdir -p "$OUT"
COMMON=(--dataset h36m --data-dir ../shared/data --hidden-size 256 --lr 2e-3 --lr-final 1e-4 --iterations 1400
        --predicted-long 100 --long-every 2 --clip-grad 1.0 --loss qt_l1_sign --val-every 350 --keep-exports
        --threads 1 --seed 3 --max-minutes "$MIN")
for v in base:1:1 scaled:50:0.02; do
  IFS=: read -r name s_in s_out <<< "$v"
  nice .venv/bin/python -m model.train "${COMMON[@]}" --velocity-input-scale "$s_in" --velocity-output-scale "$s_out" \
      --out "$OUT/$name.npz" --log "$OUT/$name.jsonl" > "$OUT/$name.out" 2>&1 &
done
wait
echo "done: $OUT/base.npz $OUT/scaled.npz (and their _it<N>.npz exports)"
