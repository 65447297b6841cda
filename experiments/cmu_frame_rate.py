"""How the CMU data's frame rate was found (BENCHMARKS.md "The CMU frame rate"), in bpy 5.0:
.venv-bpy50/bin/python -m experiments.cmu_frame_rate

1. Gait cycles: the first autocorrelation peak of the left thigh's exp map (lfemur / LeftUpLeg),
   in kept frames (every second frame, as the loaders keep), for every CMU walking file, Human3.6M
   S11's walks, and the CC_Base walks (../shared/data/external, evaluation only) read into the
   CMU model's joint space at 25 model frames per second (as the extension did before the fix).
2. The CMU model scored in its own joint space (joint positions relative to the root, metres, at
   80, 160, 320, 400, 560, 1000 ms of 25 fps frames, every 5th window of 50 + 25 frames) on the
   CC_Base walks read that way, at their speed and slowed to 0.7, against holding the pose.
"""
import glob
import os
import sys

import bpy  # noqa: F401  (the Blender module: importing it first makes pvred_blender.api importable)
import numpy as np

from bench import external_motion as em
from bench.common import ROOT, data_dir
from model import data
from pvred_blender import api
from pvred_blender.core import clips, engine, modelfile, skeletons, timing

HORIZON_FRAMES = (2, 4, 8, 10, 14, 25)


def resample(clip, speed):
    """The clip played at `speed` (linear interpolation of its columns)."""
    return timing.resample_linear(np.arange(len(clip)), clip, np.arange(0, len(clip) - 1, speed))


def model_space_ratio(eng, walks):
    sk = eng.model.skeleton

    def positions(c):
        return skeletons.forward_kinematics(sk, c[:, 3:].reshape(len(c), -1, 3)) * sk.units_to_meters
    model, hold = [], []
    for c in walks:
        for k in range(50, len(c) - 25, 5):
            obs, truth = c[k - 50:k], positions(c[k:k + 25])
            for out, pred in ((model, eng.predict_clip(obs, 25)), (hold, np.repeat(obs[-1:], 25, axis=0))):
                d = np.linalg.norm(positions(pred) - truth, axis=-1).mean(axis=-1)
                out.append([d[h - 1] for h in HORIZON_FRAMES])
    m, h = np.mean(model, axis=0), np.mean(hold, axis=0)
    return len(model), m, m / h


def main():
    shared = data_dir()
    femur = skeletons.CMU.joint_names.index("lfemur")
    for path in data.cmu_split_files(shared, "train_all", "walking"):
        frames = clips.downsample(data.load_clip_cached(path, skeletons.CMU.n_columns), 2, 0)
        print(f"CMU {os.path.basename(path)}: gait cycle {data.gait_cycle_frames(frames, femur)} kept frames")
    upleg = skeletons.H36M.joint_names.index("LeftUpLeg")
    for n in (1, 2):
        frames = clips.downsample(data.load_clip_cached(data.h36m_file(shared, 11, "walking", n),
                                                        skeletons.H36M.n_columns), 2, 0)
        print(f"Human3.6M S11 walking_{n}: gait cycle {data.gait_cycle_frames(frames, upleg)} frames (25 fps)")
    # the CC_Base walks as the CMU model saw them before the fix: 25 model frames per second
    as_25 = modelfile.load_model(os.path.join(ROOT, "pvred_blender", "models", "cmu.npz"))
    as_25 = modelfile.ModelFile(dict(as_25.meta, fps=25.0), as_25.weights)
    walks = []
    for path in sorted(glob.glob(os.path.join(em.default_data_dir(), "*.bvh"))):
        stem = os.path.splitext(os.path.basename(path))[0]
        if stem not in em.LOCOMOTION:
            continue
        obj = em.import_bvh(path)
        first, last = obj.animation_data.action.curve_frame_range
        walks.append(api.read_clip(obj, as_25, first + 1, last))
        print(f"CC_Base {stem}: gait cycle {data.gait_cycle_frames(walks[-1], femur)} frames read at 25 per second")
    eng = engine.Engine(as_25)
    for speed in (1.0, 0.7):
        n, m, ratio = model_space_ratio(eng, [resample(c, speed) for c in walks])
        print(f"CMU model on the CC_Base walks in its joint space at {speed:g} x speed, {n} windows: "
              f"{' '.join(f'{x:.3f}' for x in m)} m, over holding {' '.join(f'{x:.2f}' for x in ratio)}")
    val = [clips.downsample(data.load_clip_cached(p, skeletons.CMU.n_columns), 2, 0)
           for p in data.cmu_split_files(shared, "validation", "walking")]
    n, m, ratio = model_space_ratio(eng, val)
    print(f"CMU model on the CMU validation walk, {n} windows: over holding {' '.join(f'{x:.2f}' for x in ratio)}")


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)  # the bpy module can hang in its exit handlers
