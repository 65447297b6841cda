#!/usr/bin/env bash
# Set up, lint and run every test: bash scripts/test.sh [pytest arguments]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/setup_blender.sh
.venv/bin/ruff check .   # configuration: pyproject.toml
exec .venv/bin/python -m pytest -q "$@"
