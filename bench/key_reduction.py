"""Key reduction (extend_motion(..., reduce=DEGREES)) on real clips, in bpy 5.0:
.venv-bpy50/bin/python -m bench.key_reduction [--tolerance 1.0]

Per clip: its first 60 model frames keyed on the data set's own armature (scene at the model's
frame rate), extended by 1 s with the bundled model twice, every frame keyed and reduced. Printed
per data set: rotation keys kept over keys written, and the largest angle (degrees) between any
mapped bone's rotation played by the reduced and by the full keys, on every new frame. Clips: S11
subaction 1 of every Human3.6M action, and every CMU validation file (never S5 or the CMU test split).
Then the time of one call, with and without reduction, extending the shipped CMU walk by 2 and
10 s (60 fps, the bundled CMU model), measured in one run.
"""
import argparse
import os
import sys
import time

import bpy
import numpy as np

from bench.common import ROOT, data_dir
from model import data
from pvred_blender import anim, api
from pvred_blender.core import clips, skeletons


def dataset_clips(dataset, data_dir):
    if dataset == "h36m":
        for action in data.H36M_ACTIONS:
            path = data.h36m_file(data_dir, data.H36M_VALIDATION_SUBJECT, action, 1)
            if path:
                yield action, clips.downsample(data.load_clip_cached(path, skeletons.H36M.n_columns), 2, 0)
    else:
        for action in data.CMU_ACTIONS:
            for path in data.cmu_split_files(data_dir, "validation", action):
                yield action, clips.downsample(data.load_clip_cached(path, skeletons.CMU.n_columns), 2, 0)


def played_rotations(obj, frames):
    reader = anim.ChannelReader(obj)
    return anim.sample_bone_rotations(reader, list(obj.pose.bones), frames)


def measure(dataset, clip, tolerance):
    fps = data.FPS[dataset]
    out = []
    for reduce in (None, tolerance):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = int(fps), 1.0
        obj = api.create_armature(dataset)
        bpy.context.view_layer.objects.active = obj
        api.keyframe_clip(obj, clip[:60], dataset)
        s = api.extend_motion(obj, int(fps), model=dataset, reduce=reduce)
        frames = np.arange(s["first_frame"], s["last_frame"] + 1)
        out.append((s, played_rotations(obj, frames)))
    (_, full), (s, reduced) = out
    dot = np.abs(np.sum(full * reduced, axis=-1))
    worst = float(np.degrees(2 * np.arccos(np.clip(dot, 0, 1))).max())
    return s["reduced_keys"]["kept"], s["reduced_keys"]["of"], worst


def main(argv=None):
    p = argparse.ArgumentParser(prog=".venv-bpy50/bin/python -m bench.key_reduction",
                                description=__doc__.split("\n")[0])
    p.add_argument("--data", default=data_dir())
    p.add_argument("--tolerance", type=float, default=1.0)
    a = p.parse_args(argv)
    for dataset in ("h36m", "cmu"):
        kept = written = 0
        worst = 0.0
        n = 0
        for _, clip in dataset_clips(dataset, a.data):
            k, w, e = measure(dataset, clip, a.tolerance)
            kept, written, worst, n = kept + k, written + w, max(worst, e), n + 1
        print(f"{dataset}: {n} clips, kept {kept} of {written} rotation keys ({kept / written:.1%}), "
              f"largest error {worst:.3f} degrees (tolerance {a.tolerance:g})")
    sample = clips.read_clip(os.path.join(ROOT, "pvred_blender", "samples", "cmu_walking_5.txt.gz"), 117)[::2]
    for seconds in (2, 10):
        took = {}
        for reduce in (None, a.tolerance):
            bpy.ops.wm.read_factory_settings(use_empty=True)
            bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = 60, 1.0
            obj = api.create_armature("cmu")
            bpy.context.view_layer.objects.active = obj
            api.keyframe_clip(obj, sample[:80], "cmu")
            start = time.perf_counter()
            api.extend_motion(obj, 60 * seconds, model="cmu", reduce=reduce)
            took[reduce] = time.perf_counter() - start
        print(f"{seconds} s extended: {took[None]:.2f} s to key every frame, {took[a.tolerance]:.2f} s with "
              f"reduction ({took[a.tolerance] / took[None]:.1f}x)")


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)  # the bpy module can hang in its exit handlers
