"""What bench/ and experiments/ share (no bpy, no torch): the repository's paths and the fixed
settings of their tables."""
import importlib.util
import os

from model.protocol import REPORT_MS as HORIZONS_MS  # noqa: F401 (re-exported: the horizons every table reports)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SEED = 1234  # numpy RandomState seed of the windows' draws


def horizon_frames(fps):
    """The frames after the last observed one (1 = the first predicted) at each of HORIZONS_MS, at
    `fps` frames a second: the one conversion every table's columns use."""
    return [int(round(ms * fps / 1000.0)) for ms in HORIZONS_MS]


def data_dir():
    """The data folder: $PVRED_DATA, else ../shared/data beside the repository."""
    return os.environ.get("PVRED_DATA", os.path.join(ROOT, "..", "shared", "data"))


def need_bpy(module):
    """Exit in one line unless Blender's bpy module can be imported (after --help, which needs none)."""
    if importlib.util.find_spec("bpy") is None:
        raise SystemExit(f"error: {module} runs in Blender's Python: .venv-bpy50/bin/python -m {module}")
