"""Extend Motion speed inside Blender: blender -b --factory-startup --python bench/blender_bench.py
(or .venv-bpy50/bin/python -m bench.blender_bench with a bpy module).

A Human3.6M armature (32 bones, 31 of them below the root) with 50 observed frames at 25 fps is
extended by 100 frames with the bundled h36m model. Prints the median over runs of the whole call
and its parts (read = F-curve sampling and conversion, infer = numpy engine and the self-check,
write = keys), the same call with self_check=False (its cost), and the same keys written with
one keyframe_insert per key, for the bulk-writing ratio.
"""
import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import bpy
import numpy as np

from pvred_blender import api
from pvred_blender.core import clips

RUNS = 5


def scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = 25, 1.0
    obj = api.create_armature("h36m")
    clip = np.zeros((50, 99))
    sample = clips.read_clip(os.path.join(ROOT, "pvred_blender", "samples", "cmu_walking_5.txt.gz"), 117)
    clip[:, 3:] = sample[::2][:50, 3:99] * 0.5
    api.keyframe_clip(obj, clip, "h36m", start_frame=1)
    bpy.context.view_layer.objects.active = obj
    return obj


def keyframe_insert_write(obj, frames, quats):
    for j, pb in enumerate(obj.pose.bones):
        for f, q in zip(frames, quats[:, j]):
            pb.rotation_quaternion = q.tolist()
            # keywords: 5.0 takes keyframe_insert's arguments by keyword only
            pb.keyframe_insert("rotation_quaternion", frame=float(f), group=pb.name)


def main():
    rows = {"total": [], "read": [], "infer": [], "write": [], "total, self-check off": [],
            "infer, self-check off": [], "keyframe_insert write": []}
    for _ in range(RUNS):
        obj = scene()
        t = time.perf_counter()
        s = api.extend_motion(obj, 100, model="h36m")
        rows["total"].append(time.perf_counter() - t)
        for k, v in s["timings"].items():
            rows[k].append(v)
        obj = scene()
        t = time.perf_counter()
        s = api.extend_motion(obj, 100, model="h36m", self_check=False)
        rows["total, self-check off"].append(time.perf_counter() - t)
        rows["infer, self-check off"].append(s["timings"]["infer"])
        obj = scene()
        quats = np.tile([1.0, 0.0, 0.0, 0.0], (100, len(obj.pose.bones), 1))
        t = time.perf_counter()
        keyframe_insert_write(obj, np.arange(51, 151), quats)
        rows["keyframe_insert write"].append(time.perf_counter() - t)
    med = {k: statistics.median(v) for k, v in rows.items()}
    print(f"Blender {bpy.app.version_string}: extend a 32-bone armature by 100 frames from 50 observed, "
          f"median of {RUNS}")
    for k, v in med.items():
        print(f"  {k:<24}{v * 1e3:9.1f} ms")
    print(f"  read + write / infer    {(med['read'] + med['write']) / med['infer']:9.2f}")
    print(f"  self-check on / off     {med['total'] / med['total, self-check off']:9.2f}  (whole call)")
    print(f"  keyframe_insert / bulk  {med['keyframe_insert write'] / med['write']:9.2f}"
          "  (writing the same 3200 poses)")


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)
