#!/usr/bin/env bash
# Set up, lint and run every test: bash scripts/test.sh [pytest arguments]
#   (CI's command, .ci/run; prints the 20 slowest tests)
# Fast: bash scripts/test.sh --fast [pytest arguments]
#   lint and the numpy/torch tests only (-m "not blender and not slow": no Blender, nothing that
#   trains for long; under a minute), without setting up Blender.
set -euo pipefail
cd "$(dirname "$0")/.."
fast=0
if [ "${1:-}" = "--fast" ]; then
    fast=1
    shift
fi
bash scripts/setup.sh
if [ "$fast" = 1 ]; then
    .venv/bin/ruff check .   # configuration: pyproject.toml
    exec .venv/bin/python -m pytest -q -m "not blender and not slow" "$@"
fi
bash scripts/setup_blender.sh
.venv/bin/ruff check .   # configuration: pyproject.toml
exec .venv/bin/python -m pytest -q --durations=20 "$@"
