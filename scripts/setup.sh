#!/usr/bin/env bash
# Create .venv at the repository root with the pinned dependencies (idempotent).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
if ! .venv/bin/python -c "import torch, numpy, matplotlib, tqdm, pytest, pybvh" 2>/dev/null \
   || [ ! -x .venv/bin/ruff ] \
   || [ requirements.txt -nt .venv/.installed ]; then
    .venv/bin/pip install --quiet -r requirements.txt
    touch .venv/.installed
fi
