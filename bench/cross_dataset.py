"""Each bundled model on the other data set's walking, in bpy 5.0:
.venv-bpy50/bin/python -m bench.cross_dataset [--windows 8] [--json OUT.json]

Method (as bench/external_motion.py, on the project's own armatures):
- Human3.6M: S11 walking_1 and walking_2 (validation subject), every second frame (25 fps), keyed
  whole onto the Human3.6M armature (`create_armature("h36m")`) in a 25 fps scene.
- CMU: the validation walking file (the highest-numbered of the training files), every second frame
  (60 fps, model/data.py), keyed onto the CMU armature in a 60 fps scene.
- Per clip 8 window ends k (numpy RandomState(1234), from the own model's 50 observed frames after
  the start (2 s at 25 fps, 0.83 s at 60 fps) to 1 s before the end); keys after k deleted from
  a copy of the action; each method extends 1 s.
- Methods: the armature's own model, the other data set's model (default call with that model:
  its mapping found from the bone names; self-check on, then off), the humanoid model (trained on
  CMU and Human3.6M S1-S9 motion on the CMU skeleton; S11 and the CMU validation files are not in
  its training data), Blender's Linear extrapolation, zero-velocity.
- Error: world positions of every bone head relative to the root bone's, metres, mean over the
  bones, at 80, 160, 320, 400, 560, 1000 ms; then the mean over windows.
S5 and the CMU test split are never read.
"""
import argparse
import json
import os
import sys
import time

import numpy as np

from bench.common import HORIZONS_MS, SEED, data_dir, horizon_frames, need_bpy
from model import data
from pvred_blender.core import clips, skeletons
from pvred_blender.core.errors import PVREDError

OBSERVED = 50  # model frames before the first window end
NAMES = {"h36m": "Human3.6M", "cmu": "CMU"}
HUMANOID = "humanoid model"


def walking_clips(dataset, data_dir):
    """[(label, frames at the data set's fps)] of the validation walking files."""
    if dataset == "h36m":
        return [(f"S11 walking_{n}", clips.downsample(data.load_clip_cached(
            data.h36m_file(data_dir, data.H36M_VALIDATION_SUBJECT, "walking", n), skeletons.H36M.n_columns), 2, 0))
            for n in (1, 2)]
    path = data.cmu_split_files(data_dir, "validation", "walking")[0]
    frames = data.load_clip_cached(path, skeletons.CMU.n_columns)
    return [(os.path.basename(path).split(".")[0], clips.downsample(frames, 2, 0))]


def bone_positions(obj, root, frames):
    """(frames, bones, 3) world bone heads relative to the root bone's, metres."""
    import bpy
    out = []
    for f in frames:
        bpy.context.scene.frame_set(int(f))
        heads = np.array([tuple(obj.matrix_world @ pb.head) for pb in obj.pose.bones])
        out.append(heads - np.array(tuple(obj.matrix_world @ obj.pose.bones[root].head)))
    return np.array(out)


def evaluate_clip(dataset, clip, n_windows):
    import bpy  # Blender's modules: imported to run, not for --help

    from bench import external_motion as em
    from pvred_blender import api
    other = "cmu" if dataset == "h36m" else "h36m"
    methods = [f"{NAMES[dataset]} model (its own data)", f"{NAMES[other]} model",
               f"{NAMES[other]} model, self-check off (plain PVRED)", "Blender: Linear extrapolation", "zero-velocity"]
    if "humanoid" in api.bundled_models():
        methods[3:3] = [HUMANOID]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    fps = data.FPS[dataset]
    bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = int(fps), 1.0
    obj = api.create_armature(dataset)
    bpy.context.view_layer.objects.active = obj
    last = int(api.keyframe_clip(obj, clip, dataset, start_frame=1))
    root = obj.pose.bones[0].name
    rng = np.random.RandomState(SEED)
    lo, hi = 1 + OBSERVED, last - int(fps)
    ends = rng.randint(lo, hi + 1, size=n_windows)
    offsets = horizon_frames(fps)
    errors = {m: [] for m in methods}
    original = obj.animation_data.action
    for k in ends:
        frames = [k + o for o in offsets]
        truth = bone_positions(obj, root, frames)
        truncated = em.assign_copy(obj, original)
        em.delete_keys_outside(obj, 1, k)
        for method in methods:
            work = em.assign_copy(obj, truncated)
            try:
                if method == HUMANOID:
                    api.extend_motion(obj, int(fps), model="humanoid")
                elif method.startswith(NAMES[dataset]):
                    api.extend_motion(obj, int(fps), model=dataset)
                elif method.startswith(NAMES[other]):
                    api.extend_motion(obj, int(fps), model=other, self_check="self-check off" not in method)
                elif method.startswith("Blender"):
                    em.apply_method(obj, em.LINEAR)
                errors[method].append(np.linalg.norm(bone_positions(obj, root, frames) - truth, axis=-1)
                                      .mean(axis=1).tolist())
            except PVREDError as err:
                errors[method].append(str(err))
            finally:
                obj.animation_data.action = original
                for pb in obj.pose.bones:
                    pb.rotation_mode = "QUATERNION"
                bpy.data.actions.remove(work)
        bpy.data.actions.remove(truncated)
    return errors


def main(argv=None):
    p = argparse.ArgumentParser(prog=".venv-bpy50/bin/python -m bench.cross_dataset",
                                description=__doc__.split("\n")[0])
    p.add_argument("--data", default=data_dir())
    p.add_argument("--windows", type=int, default=8)
    p.add_argument("--json")
    a = p.parse_args(argv)
    need_bpy("bench.cross_dataset")
    start = time.perf_counter()
    result = {}
    for dataset in ("h36m", "cmu"):
        per_method = {}
        for _, clip in walking_clips(dataset, a.data):
            for method, rows in evaluate_clip(dataset, clip, a.windows).items():
                per_method.setdefault(method, []).extend(rows)
        result[dataset] = per_method
        n = len(next(iter(per_method.values())))
        print(f"\n| {NAMES[dataset]} walking on its armature, {n} windows (m) | "
              + " | ".join(map(str, HORIZONS_MS)) + " |\n" + "|---" * (len(HORIZONS_MS) + 1) + "|")
        for method, rows in per_method.items():
            refused = [r for r in rows if isinstance(r, str)]
            cells = [f"refused: {refused[0]}"] if refused else [f"{x:.3f}" for x in np.mean(rows, axis=0)]
            print(f"| {method} | " + " | ".join(cells) + " |")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(result, f)
    print(f"\n{time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)  # the bpy module can hang in its exit handlers
