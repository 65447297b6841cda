#!/usr/bin/env bash
# Score model files for the selection rules in BENCHMARKS.md: Human3.6M on S11 with 256 windows
# per action (mirror averaging on and off), CMU on its validation files (80 windows, zyx Euler);
# one line per file and setting: six-horizon mean of the average, its 80 and 1000 ms entries.
# JSON results are cached in OUT_DIR so that a rerun only scores new files.
#   bash experiments/score_exports.sh h36m|cmu OUT_DIR MODEL.npz [MODEL.npz ...]
# OBSERVED=N: the models see only the last N of each window's 50 frames (short clips);
# MIRROR="on": only that Human3.6M mirror-averaging setting (default "on off"; for CMU "model"
# unless given). SEAM=N: the seam blend over N frames (core/seam.py; default: as the file says).
set -euo pipefail
cd "$(dirname "$0")/.."
DATASET="$1"; OUT="$2"; shift 2
mkdir -p "$OUT"
for model in "$@"; do
  name="$(basename "$model" .npz)"
  if [ "$DATASET" = h36m ]; then settings="${MIRROR:-on off}"; else settings="${MIRROR:-model}"; fi
  observed=(); tag=""
  if [ -n "${OBSERVED:-}" ]; then observed=(--observed "$OBSERVED"); tag="_o$OBSERVED"; fi
  if [ -n "${SEAM:-}" ]; then observed+=(--seam-frames "$SEAM"); tag="${tag}_s$SEAM"; fi
  for s in $settings; do
    json="$OUT/${name}_$s$tag.json"
    if [ ! -s "$json" ] || [ "$model" -nt "$json" ]; then
      if [ "$DATASET" = h36m ]; then
        .venv/bin/python -m model.evaluate --dataset h36m --data-dir ../shared/data --subject S11 --windows 256 \
            --model "$model" --mirror-average "$s" "${observed[@]}" --json "$json" > /dev/null
      else
        .venv/bin/python -m model.evaluate --dataset cmu --data-dir ../shared/data --split validation \
            --model "$model" --mirror-average "$s" "${observed[@]}" --json "$json" > /dev/null
      fi
    fi
    .venv/bin/python -c "import json,sys; a=json.load(open(sys.argv[1]))['average']; print(f'{sys.argv[2]:<32} {sys.argv[3]:<6} mean {sum(a[:6])/6:.3f}  80 ms {a[0]:.3f}  1000 ms {a[5]:.3f}')" "$json" "$name$tag" "$s"
  done
done
