"""Can a loop of the observed cycle, or holding the pose, blended into the default prediction
within the first second, help? In numpy:
.venv/bin/python -m experiments.archive.loop_blend [--candidate loop|hold] [--sources train extra]
[--windows 8]

Windows: per sequence numpy RandomState(1234) draws --windows ends with longrun.HISTORY_SECONDS of
history and 1 s of continuation (experiments.self_check.windows_of). Per window: the default
prediction of the model file (its seam; the self-check as the file trusts it), and where
longrun.find_period finds a cycle in the observed window, the loop of its last cycle from model
frame 1 (phase and heading matched to the network's first frame); for every weight w in
{0, 0.1, ..., 1} the per-joint nlerp of the two, errors as experiments.default_vs_plain (joint
positions relative to the root, m; the protocol's SRNN Euler angles, rad) at 80-1000 ms. Windows
without a cycle keep the network (w does not change them). Means over windows, then actions.
--candidate hold: the last observed pose held, in every window. Sources: "train" (the CMU
training split), "extra" (runs/converted/extra_as_cmu.npz, train_extra on the CMU skeleton), or a
converted file's path.

Archived (experiments/archive/, docs/tools.md): its result was not adopted (docs/benchmarks/
default_per_set.md, "Two blends that did not help on the training data").
"""
import argparse
import os

import numpy as np

from bench.common import data_dir
from experiments.default_vs_plain import action_means, both_errors
from experiments.fit_self_check import training_sequences
from experiments.self_check import MIN_CONTEXT, ROOT, frames_at_horizons, windows_of
from pvred_blender.core import longrun, planning, rotations
from pvred_blender.core.engine import Engine

GRID = np.round(np.arange(0.0, 1.0001, 0.1), 1)
MODEL = os.path.join(ROOT, "pvred_blender", "models", "cmu_extra.npz")


def sources_of(names, data_dir):
    """[(name, sequences)]: "extra" names the converted train_extra file, the rest go to
    fit_self_check.training_sequences ("train" or a converted file's path)."""
    extra = os.path.join(ROOT, "runs", "converted", "extra_as_cmu.npz")
    return [(name, training_sequences("cmu", data_dir, (extra if name == "extra" else name,))) for name in names]


def loop_candidate(skel, observed, network, fps):
    """(n, J, 3) exp maps of the observed window's last cycle looped from model frame 1 (the
    long-run fallback's loop), or None where the motion does not repeat."""
    period = longrun.find_period(skel, observed, fps)
    return None if period is None else longrun.cycle_loop(skel, observed, network, 1, period)


def run(engine, seqs, n_windows, candidate="loop"):
    skel, fps = engine.model.skeleton, float(engine.model.meta["fps"])
    n_future, frames_at = int(round(fps)), frames_at_horizons(fps)
    n_history = int(round(longrun.HISTORY_SECONDS * fps))
    per_action, total, looped = {}, 0, 0
    for seq, e, window, truth in windows_of(engine, seqs, n_windows, n_history):
        truth_joints = seq.frames[e + 1:e + 1 + n_future, 3:].reshape(n_future, -1, 3)
        p = planning.predict(engine, window, engine.observed_length, n_future, MIN_CONTEXT)
        if p.still:
            loop = None
        elif candidate == "hold":
            loop = np.repeat(window.joint_expmaps[-1:], n_future, axis=0)
        else:
            loop = loop_candidate(skel, window.joint_expmaps, p.joints, fps)
        rows = per_action.setdefault(seq.action, {float(w): {"positions": [], "angles": []} for w in GRID})
        q_net = rotations.expmap_to_quat(p.joints)
        q_loop = None if loop is None else rotations.in_hemisphere_of(rotations.expmap_to_quat(loop), q_net)
        for w in GRID:
            joints = p.joints if loop is None or w == 0 else \
                rotations.quat_to_expmap(rotations.nlerp(q_net, q_loop, np.full((n_future, 1), w)))
            for metric, value in both_errors(skel, joints, truth, truth_joints, frames_at).items():
                rows[float(w)][metric].append(value)
        total += 1
        looped += loop is not None
    return action_means(per_action), total, looped


def main():
    parser = argparse.ArgumentParser(prog=".venv/bin/python -m experiments.archive.loop_blend",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--candidate", choices=("loop", "hold"), default="loop")
    parser.add_argument("--data-dir", default=data_dir())
    parser.add_argument("--model", default=MODEL)
    parser.add_argument("--sources", nargs="+", default=["train", "extra"])
    parser.add_argument("--windows", type=int, default=8)
    args = parser.parse_args()
    engine = Engine(args.model)
    for name, seqs in sources_of(args.sources, args.data_dir):
        means, total, looped = run(engine, seqs, args.windows, args.candidate)
        print(f"\n{name}: {total} windows, {args.candidate} blended in {looped}")
        for metric in ("positions", "angles"):
            base = means[0.0][metric]
            print(f"{metric}, plain: " + " ".join(f"{v:.4f}" for v in base))
            for w in GRID[1:]:
                print(f"  w {w:.1f}: " + " ".join(f"{q:.3f}" for q in means[float(w)][metric] / base), flush=True)


if __name__ == "__main__":
    main()
