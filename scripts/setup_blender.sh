#!/usr/bin/env bash
# Install the three Blender builds the tests run in (idempotent):
#   Debian's Blender 3.4 executable (+ python3-numpy for its system Python),
#   the PyPI bpy 4.5 and 5.0 modules, one virtual environment each (.venv-bpy45, .venv-bpy50),
#   and Xvfb, for the one test that needs a Blender window (undo).
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v blender >/dev/null || ! dpkg -s python3-numpy >/dev/null 2>&1 || ! command -v xvfb-run >/dev/null; then
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq blender python3-numpy xvfb xauth >/dev/null
fi
for spec in "45 bpy==4.5.15" "50 bpy==5.0.1"; do
    set -- $spec
    venv=".venv-bpy$1"
    if [ ! -x "$venv/bin/python" ]; then
        python3 -m venv "$venv"
    fi
    if ! "$venv/bin/python" -c "import bpy" 2>/dev/null; then
        "$venv/bin/pip" install --quiet "$2"
    fi
done
