#!/usr/bin/env bash
# Set up and run every test: bash scripts/test.sh [pytest arguments]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/setup_blender.sh
exec .venv/bin/python -m pytest -q "$@"
