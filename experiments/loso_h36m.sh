#!/usr/bin/env bash
# Leave-one-subject-out Human3.6M models (issue 26): for each training subject K of S1, S6, S7, S8,
# S9, the shipped h36m.npz recipe trained on the other four, validated on K (never S5 or S11):
#   bash experiments/loso_h36m.sh 1 6 7      # the subjects to leave out, one run after another
# Outputs runs/loso/sK.npz (exported with h36m.npz's inference settings); judged by
# `.venv/bin/python -m experiments.default_vs_plain --loso runs/loso` (docs/benchmarks/default_per_set.md).
# The recipe is h36m.npz's (docs/benchmarks/shipped_models.md) with its second stage cut from 4000
# to 1500 iterations, for time on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
COMMON="--dataset h36m --data-dir ../shared/data --mirror --velocity-input-scale 50 --velocity-output-scale 0.02
  --clip-grad 1.0 --loss qt_l1_sign --keep-exports --checkpoint-every 500 --threads 1 --val-every 500
  --hidden-size 256 --dropout 0.4 --still-fraction 0.5"
for k in "$@"; do
  case $k in 1|6|7|8|9) ;; *) echo "leave out one of the training subjects 1 6 7 8 9, not $k" >&2; exit 1;; esac
  others=$(for s in 1 6 7 8 9; do if [ "$s" != "$k" ]; then printf '%s,' "$s"; fi; done); others=${others%,}
  out=runs/loso/s$k
  $PY -m model.train $COMMON --train-subjects "$others" --val-subject "$k" --lr 2e-3 --lr-final 1e-5 \
    --iterations 2000 --out "${out}_a.npz" --checkpoint "${out}_a.ckpt" --log "${out}_a.jsonl" --seed 22
  $PY -m model.train $COMMON --train-subjects "$others" --val-subject "$k" --lr 1e-3 --lr-final 1e-5 \
    --init "${out}_a_it1500.npz" --observed-min 10 --iterations 1500 --out "${out}_b.npz" \
    --checkpoint "${out}_b.ckpt" --log "${out}_b.jsonl" --seed 31
  $PY -m model.export "${out}_b.npz" "$out.npz" --float16 --mirror-average --seam-frames 2 \
    --self-check-shrink 0.04:0,1:0 --data h36m --name "h36m_without_s$k"
done
