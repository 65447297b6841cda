"""How fast the velocity that Blend eases from (after a bone's last key) should die away, in numpy:
.venv/bin/python -m experiments.archive.blend_half_life [--data-dir ../shared/data] [--windows 8]

Blend (api.extend_motion(blend=...)) goes from the old motion into the prediction over the blend
time; past a bone's last key the old motion is the held pose, which slows the limbs at the seam
(a new-user trial). The candidate: each rotation turning on from its last frame's angular
velocity, slowed by half every half-life (undamped, a long blend swings a limb on at full speed,
found in a review). Measured here with a perfect prediction (the real continuation),
so the error is only what easing from the old motion costs: per seam, the largest over the blend
of the mean joint angle (degrees) between the blended and the real rotations; joints whose columns
never move and the root are left out. Scene frames = the data's frames (Human3.6M at 25 fps,
CMU at 60). Windows: training data only (Human3.6M S1, S6, S7, S8, S9, the CMU training split), per
sequence numpy RandomState(1234) draws --windows seams with 1 s after them.

Rule, written before the run: the half-life (from 0.05, 0.1, 0.2, 0.4 s) with the lowest mean,
over the four blend times and the two data sets, of its error over held's; it must be below held
at every blend time on both, else Blend eases from the held pose as before.

Archived (experiments/archive/, docs/tools.md): its result was not adopted.
"""
import argparse

import numpy as np

from bench.common import data_dir
from model import data
from pvred_blender.core import fallback, planning, rotations

HALF_LIVES_S = (0.05, 0.1, 0.2, 0.4)
BLEND_S = (0.1, 0.3, 0.5, 1.0)
FPS = {"h36m": 25.0, "cmu": 60.0}


def continued(last_two, times, seam, half_life_frames):
    """(n, J, 4): each joint turning on from its velocity over the seam's last frame, which halves
    every half_life_frames (fallback.damped_time)."""
    d = fallback.damped_time(np.asarray(times) - seam, half_life_frames)
    return rotations.keep_turning_at(last_two[0], last_two[1], d)


def angle_degrees(a, b):
    return np.degrees(2.0 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0.0, 1.0)))


def blend_errors(quaternions, seam, fps, moving):
    """{method: [error per blend time]} for one seam of (T, J, 4) joint rotations."""
    out = {}
    last_two = quaternions[seam - 1:seam + 1]
    for blend in BLEND_S:
        n = int(round(blend * fps))
        times = seam + np.arange(1, n + 1, dtype=np.float64)
        truth = quaternions[seam + 1:seam + 1 + n]
        olds = {"held": np.broadcast_to(last_two[1], truth.shape)}
        for h in HALF_LIVES_S:
            olds[h] = continued(last_two, times, seam, h * fps)
        for name, old in olds.items():
            q, _ = planning.blend_from_old(times, float(seam), n, np.array(old), truth, np.zeros((n, 3)),
                                            np.zeros((n, 3)))
            out.setdefault(name, []).append(angle_degrees(q, truth)[:, moving].mean(axis=1).max())
    return out


def run(dataset, data_dir, n_windows):
    fps = FPS[dataset]
    seqs = data.load_h36m(data_dir, data.H36M_TRAIN_SUBJECTS) if dataset == "h36m" else data.load_cmu(data_dir, "train")
    rows = {}
    for seq in seqs:
        J = (seq.frames.shape[1] - 3) // 3
        expmaps = seq.frames[:, 3:].reshape(len(seq.frames), J, 3)
        moving = np.flatnonzero(np.abs(np.diff(expmaps, axis=0)).max(axis=(0, 2)) > 1e-9)
        moving = moving[moving > 0]  # not the root (Human3.6M stores it as increments)
        q = rotations.quat_continuity(rotations.expmap_to_quat(expmaps), axis=0)
        hi = len(q) - 1 - int(round(fps))
        if hi < 2:
            continue
        for seam in np.random.RandomState(1234).randint(1, hi + 1, size=n_windows):
            for name, errors in blend_errors(q, int(seam), fps, moving).items():
                rows.setdefault(name, []).append(errors)
    return {name: np.mean(v, axis=0) for name, v in rows.items()}, len(rows["held"])


def main():
    parser = argparse.ArgumentParser(prog=".venv/bin/python -m experiments.archive.blend_half_life",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--data-dir", default=data_dir())
    parser.add_argument("--windows", type=int, default=8)
    args = parser.parse_args()
    ratios = {}
    for dataset in ("h36m", "cmu"):
        errors, n = run(dataset, args.data_dir, args.windows)
        print(f"{dataset} training windows: {n}; largest mean joint angle error over the blend (degrees)")
        print("| old motion | " + " | ".join(f"blend {b:g} s" for b in BLEND_S) + " |")
        for name, e in errors.items():
            label = "held pose" if name == "held" else f"continued, half-life {name:g} s"
            print(f"| {label} | " + " | ".join(f"{v:.2f}" for v in e) + " |")
            if name != "held":
                ratios.setdefault(name, []).append(e / errors["held"])
    scores = {h: float(np.mean(r)) for h, r in ratios.items()}
    best = min(scores, key=scores.get)
    print("mean error over held's: " + ", ".join(f"{h:g} s {v:.3f}" for h, v in scores.items()))
    below = all(np.all(r < 1.0) for r in ratios[best])
    print(f"chosen by the rule: half-life {best:g} s" if below else
          "no half-life is below held at every blend time: Blend keeps easing from the held pose")


if __name__ == "__main__":
    main()
