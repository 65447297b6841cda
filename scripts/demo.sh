#!/usr/bin/env bash
# Set up and run the main job: bash scripts/demo.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/python -m model.demo "$@"
