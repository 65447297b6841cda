#!/usr/bin/env bash
# The main job: set up, build and extend the sample scene in Blender, draw and score it.
#   bash scripts/demo.sh [OUT_DIR]   -> OUT_DIR/sample_extended.blend, OUT_DIR/sample_filmstrip.png
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-out}"
bash scripts/setup.sh
bash scripts/setup_blender.sh
export BLENDER_USER_CONFIG="$(mktemp -d)" BLENDER_USER_SCRIPTS="$(mktemp -d)"
blender -b --factory-startup --python demo/sample_scene.py -- "$OUT" 2>&1 | grep -E "Info|Error|saved|Traceback|rror:" || true
test -f "$OUT/sample_extended.npz" || { echo "error: the Blender step wrote no result" >&2; exit 1; }
.venv/bin/python -m demo.score_sample "$OUT"
