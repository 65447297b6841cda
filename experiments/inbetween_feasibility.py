"""Can the extension's networks fill a gap better than interpolating the keys around it? A numpy
probe for issue 28 (Fill Gap), before any of it is built:
.venv/bin/python -m experiments.inbetween_feasibility [--windows 8]

Each bundled model on its own validation data (the CMU model on CMU validation, the Human3.6M
model on S11), gaps of 5, 15 and 30 frames at 30 fps (0.17, 0.5 and 1 s, taken at the model's
rate), windows drawn per sequence with RandomState(bench.common.SEED), 50 model frames before
the gap and after it. Error: the mean over the gap's frames of the root-relative joint positions'
distance to the real motion (m; the root's orientation included, its travel not). Methods, all
from the frames outside the gap only:
- linear: each joint's rotation interpolated from the gap's first key to its last (normalised
  linear, as Blender's Linear keys play quaternion curves);
- cubic: each quaternion component on a cubic Hermite curve with the keys' own slopes at both
  ends (finite differences of the neighbouring keys), normalised (close to Blender's Bezier keys);
- forward: the network from the 50 frames before the gap, each joint's miss at the gap's end
  turned away along the gap (smoothstep);
- backward: the same network on the 50 frames after the gap played backwards, corrected at the
  gap's start likewise;
- both: forward and backward blended linearly across the gap.
"""
import argparse

import numpy as np

from bench.common import SEED, data_dir
from experiments.self_check import MODELS, sequences
from pvred_blender.core import inbetween, planning, rootmotion, rotations, selfcheck, timing
from pvred_blender.core.engine import Engine

GAPS_30FPS = (5, 15, 30)
CONTEXT = 50


def played_backwards(skel, window):
    """An ObservedWindow played backwards: every frame's state in the same world frame, the root
    columns rebuilt as the skeleton stores them (from the state of the frame before, in reversed
    time, which is dropped)."""
    rev = {name: getattr(window, name)[::-1] for name in ("clip", "joint_expmaps", "bone_quaternions",
                                                          "root_positions", "root_orientations")}
    clip = np.array(rev["clip"], copy=True)
    clip[:, :6] = rootmotion.relative_root(rev["root_positions"], rev["root_orientations"], skel,
                                           (rev["root_positions"][0], rev["root_orientations"][0]))
    return planning.ObservedWindow(window.times, window.step, window.scene_fps, clip[1:], rev["joint_expmaps"][1:],
                                   rev["bone_quaternions"][1:], rev["root_positions"][1:],
                                   rev["root_orientations"][1:])


def corrected(q_pred, q_target, n):
    """q_pred (n + 1, J, 4) for gap frames 1..n and the key after it: its miss at the key turned
    away along the gap, weight smoothstep(k / (n + 1))."""
    miss = rotations.quat_multiply(q_target, rotations.quat_conjugate(q_pred[-1]))
    w = timing.smoothstep(np.arange(1, n + 2) / (n + 1))[:, None]
    return rotations.quat_multiply(rotations.quat_power(miss[None], w), q_pred)[:n]


def fills(engine, skel, fps, frames, first, n):
    """({method: joint quaternions (n, J, 4)} for the gap frames first+1..first+n, the real ones)."""
    lo = first - CONTEXT - 2
    big = planning.window_from_clip(skel, frames[lo:first + n + CONTEXT + 3], fps)  # one world frame for all
    g = first - lo  # the gap's first key, in the big window
    q = rotations.quat_continuity(rotations.expmap_to_quat(big.joint_expmaps), axis=0)
    a, b = q[g], q[g + n + 1]  # the keys at `first` and after the gap
    ta, tb = q[g] - q[g - 1], q[g + n + 2] - q[g + n + 1]  # their slopes, per frame
    s = np.arange(1, n + 1) / (n + 1)
    out = {"linear": rotations.nlerp(a[None], b[None], s[:, None])}
    cubic = hermite(a, ta, b, tb, n)
    out["cubic"] = cubic / np.linalg.norm(cubic, axis=-1, keepdims=True)
    before = big.frames(g - CONTEXT + 1, g + 1)
    fwd_q = rotations.expmap_to_quat(planning.predict(engine, before, CONTEXT, n + 1).plain)
    out["forward"] = corrected(fwd_q, b, n)
    after = played_backwards(skel, big.frames(g + n + 1, g + n + 2 + CONTEXT))
    back_q = rotations.expmap_to_quat(planning.predict(engine, after, CONTEXT, n + 1).plain)
    out["backward"] = corrected(back_q, a, n)[::-1]
    w = (np.arange(1, n + 1) / (n + 1))[:, None]
    out["both"] = rotations.nlerp(out["forward"], out["backward"], w)
    # the keys' cubic plus the network's own shape: its frames less the cubic through its own ends
    shapes = []
    for pred, back in ((fwd_q, False), (back_q, True)):
        p = rotations.quat_continuity(np.concatenate([(q[g] if not back else q[g + n + 1])[None], pred]), axis=0)
        own = hermite(p[0], p[1] - p[0], p[n + 1], p[n + 1] - p[n], n)
        shape = p[1:n + 1] - own
        shapes.append(shape[::-1] if back else shape)
    mixed = cubic + (1 - w[..., None]) * shapes[0] + w[..., None] * shapes[1]
    out["cubic+network"] = mixed / np.linalg.norm(mixed, axis=-1, keepdims=True)
    return out, q[g + 1:g + n + 1]


def hermite(a, ta, b, tb, n):
    """Quaternion components (n, J, 4) on the cubic Hermite curve from a (slope ta per frame) to
    b (slope tb) over the n frames between them (not normalised): core/inbetween.hermite."""
    return inbetween.hermite(a, (n + 1) * ta, b, (n + 1) * tb, np.arange(1, n + 1) / (n + 1))


def run(dataset, n_windows):
    engine = Engine(MODELS[dataset])
    skel, fps = engine.model.skeleton, float(engine.model.meta["fps"])
    results = {}
    for gap30 in GAPS_30FPS:
        n = int(round(gap30 / 30.0 * fps))
        errs = {}
        for seq in sequences(dataset, data_dir()):
            rng = np.random.RandomState(SEED)
            lo, hi = CONTEXT + 2, len(seq.frames) - n - CONTEXT - 4
            if hi <= lo:
                continue
            for first in rng.randint(lo, hi, size=n_windows):
                methods, truth = fills(engine, skel, fps, seq.frames, first, n)
                P_true = selfcheck.relative_positions(skel, truth)
                for name, q in methods.items():
                    d = np.linalg.norm(selfcheck.relative_positions(skel, q) - P_true, axis=-1).mean()
                    errs.setdefault(name, []).append(d * skel.units_to_meters)
        results[gap30] = {k: (float(np.mean(v)), len(v)) for k, v in errs.items()}
    return results


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--windows", type=int, default=8)
    ap.add_argument("--sets", nargs="+", default=["h36m", "cmu"], choices=["h36m", "cmu"])
    a = ap.parse_args()
    for dataset in a.sets:
        print(f"{dataset} ({'S11' if dataset == 'h36m' else 'CMU validation'}), mean joint error over the gap, m")
        for gap30, row in run(dataset, a.windows).items():
            best = min(row["linear"][0], row["cubic"][0])
            cells = "  ".join(f"{k} {v:.4f}" for k, (v, _) in row.items())
            ratios = ", ".join(f"{k} {row[k][0] / best:.3f}" for k in ("both", "cubic+network"))
            print(f"  gap {gap30:2d} frames at 30 fps ({row['linear'][1]} windows): {cells}; over the better "
                  f"interpolation: {ratios}")


if __name__ == "__main__":
    main()
