"""What bench/ and experiments/ share (no bpy, no torch): the repository's paths and the fixed
settings of their tables."""
import importlib.util
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HORIZONS_MS = (80, 160, 320, 400, 560, 1000)  # the horizons every table reports
SEED = 1234  # numpy RandomState seed of the windows' draws


def data_dir():
    """The data folder: $PVRED_DATA, else ../shared/data beside the repository."""
    return os.environ.get("PVRED_DATA", os.path.join(ROOT, "..", "shared", "data"))


def need_bpy(module):
    """Exit in one line unless Blender's bpy module can be imported (after --help, which needs none)."""
    if importlib.util.find_spec("bpy") is None:
        raise SystemExit(f"error: {module} runs in Blender's Python: .venv-bpy50/bin/python -m {module}")
