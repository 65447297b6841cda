#!/usr/bin/env bash
# Ablations of Tables VIII-IX with one short budget each (Human3.6M, validated on S11):
#   bash experiments/ablations.sh [OUT_DIR] [ITERATIONS] [PARALLEL] [EXTRA TRAINER FLAGS ...]
# Variants: full PVRED; VEL off; POS off; QT off (exp-map L1); all off = residual GRU (exp-map L2);
# and Eq. 13 exactly as printed (plain qt_l1) against the sign-invariant loss used for the others.
# Same seed, hidden size, schedule and iteration count for every variant; each exports OUT/<variant>.npz.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-runs/ablations}"; ITERS="${2:-1200}"; PAR="${3:-2}"; shift $(( $# < 3 ? $# : 3 )); EXTRA=("$@")
mkdir -p "$OUT"
COMMON=(--dataset h36m --data-dir ../shared/data --hidden-size 256 --lr 2e-3 --lr-final 1e-4 --iterations "$ITERS"
        --val-every 300 --threads 1 --seed 7 "${EXTRA[@]}")
declare -A VARIANTS=(
  [full]="--loss qt_l1_sign"
  [no_vel]="--no-velocity --loss qt_l1_sign"
  [no_pos]="--no-position --loss qt_l1_sign"
  [no_qt]="--no-qt --loss expmap_l1"
  [residual_gru]="--no-velocity --no-position --no-qt --loss expmap_l2"
  [full_paper_loss]="--loss qt_l1"
)
run() {
  name="$1"; shift
  nice -n 10 .venv/bin/python -W ignore -m model.train "${COMMON[@]}" "$@" --out "$OUT/$name.npz" \
      --log "$OUT/$name.jsonl" > "$OUT/$name.out" 2>&1
  echo "done $name"
}
for name in full no_vel no_pos no_qt residual_gru full_paper_loss; do
  run "$name" ${VARIANTS[$name]} &
  while [ "$(jobs -rp | wc -l)" -ge "$PAR" ]; do sleep 5; done
done
wait
