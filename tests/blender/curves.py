"""Curve snapshots for the Blender checks (tests only, not shipped in the add-on)."""
import numpy as np

from pvred_blender import compat


def snapshot(obj):
    """Every F-curve of the object's action as {(path, index): keyframe array} (to compare before and after)."""
    out = {}
    for fc in compat.action_fcurves(obj):
        n = len(fc.keyframe_points)
        co = np.empty(2 * n, dtype=np.float32)
        fc.keyframe_points.foreach_get("co", co)
        out[(fc.data_path, fc.array_index)] = co
    return out
