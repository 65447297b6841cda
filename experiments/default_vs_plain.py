"""The default prediction (self-check and still gate on) against plain inference, on each
validation set by itself, in joint positions and in the benchmark's angle metric, in numpy:
.venv/bin/python -m experiments.default_vs_plain [--windows 32] [--converted-windows 8]

The rule (docs/benchmarks/default_per_set.md): on no set is the default more than 1% worse than
plain inference at any horizon, in positions or in angles. Sets, each with the model Model Auto
gives such a rig: the CMU model on CMU validation and on each Human3.6M subject converted to the
CMU skeleton (runs/converted/h36m_sN_as_cmu.npz); the Human3.6M model on S11 and on CMU
validation converted to the Human3.6M skeleton (runs/converted/cmu_validation_as_h36m.npz, made by
`.venv-bpy50/bin/python -m experiments.convert_datasets cmu h36m ... --split validation`). --loso
DIR: each Human3.6M training subject K by itself with DIR/sK.npz, a model trained without K
(experiments/loso_h36m.sh). Windows,
history and the position error as in experiments.self_check (full history); angles: the
protocol's SRNN Euler error of the joints (model.protocol.euler_error) at the same horizons.
"""
import argparse
import os

import numpy as np

from bench.common import data_dir
from experiments.self_check import (
    HORIZONS_MS,
    MIN_CONTEXT,
    MODELS,
    ROOT,
    frames_at_horizons,
    full_history_windows,
    joint_errors,
)
from model.protocol import euler_error
from pvred_blender.core import planning
from pvred_blender.core.engine import Engine

SUBJECTS = (1, 6, 7, 8, 9, 11)
LOSO_SUBJECTS = (1, 6, 7, 8, 9)  # the Human3.6M model's training subjects, each left out once
TOLERANCE = 1.01


def as_clip(joints):
    """(n, J, 3) joint exp maps as dataset-layout rows (root columns zero: the metric ignores them)."""
    return np.concatenate([np.zeros((len(joints), 3)), joints.reshape(len(joints), -1)], axis=-1)


def both_errors(skel, joints, truth, truth_joints, frames_at):
    """{"positions": m, "angles": rad} of predicted joint exp maps (n, J, 3) at model frames
    frames_at: root-relative joint positions against truth, the protocol's SRNN Euler error
    against the real joint exp maps truth_joints."""
    angles = euler_error(as_clip(joints)[None], as_clip(truth_joints)[None])
    return {"positions": joint_errors(skel, joints, truth, frames_at), "angles": angles[frames_at - 1]}


def action_means(per_action):
    """{method: {metric: per-horizon mean over actions of the mean over windows}} of
    per_action = {action: {method: {metric: [per-window rows]}}}."""
    methods = next(iter(per_action.values()))
    return {m: {k: np.mean([np.mean(a[m][k], axis=0) for a in per_action.values()], axis=0)
                for k in ("positions", "angles")} for m in methods}


def run(dataset, data_dir, n_windows, converted=None, model_path=None, subject=None):
    """{method: {"positions": per-horizon m, "angles": per-horizon rad}} for plain and default,
    each the mean over actions of the mean over windows; and the window count."""
    engine = Engine(model_path or MODELS[dataset])
    skel, fps = engine.model.skeleton, float(engine.model.meta["fps"])
    context, n_future, frames_at = engine.observed_length, int(round(fps)), frames_at_horizons(fps)
    per_action, total = {}, 0
    for seq, e, window, truth in full_history_windows(engine, dataset, data_dir, n_windows, converted, subject):
        truth_joints = seq.frames[e + 1:e + 1 + n_future, 3:].reshape(n_future, -1, 3)
        p = planning.predict(engine, window, context, n_future, MIN_CONTEXT)
        rows = per_action.setdefault(seq.action, {m: {"positions": [], "angles": []} for m in ("plain", "default")})
        for method, joints in (("plain", p.plain), ("default", p.joints)):
            for metric, value in both_errors(skel, joints, truth, truth_joints, frames_at).items():
                rows[method][metric].append(value)
        total += 1
    return action_means(per_action), total


def main():
    parser = argparse.ArgumentParser(prog=".venv/bin/python -m experiments.default_vs_plain",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--data-dir", default=data_dir())
    parser.add_argument("--converted-dir", default=os.path.join(ROOT, "runs", "converted"))
    parser.add_argument("--windows", type=int, default=32)
    parser.add_argument("--converted-windows", type=int, default=8)
    parser.add_argument("--cmu-model", help="another model file of the CMU skeleton in the CMU model's place")
    parser.add_argument("--only", choices=("cmu", "h36m"), help="only that skeleton's sets")
    parser.add_argument("--loso", metavar="DIR",
                        help="instead: each Human3.6M training subject K by itself, with DIR/sK.npz, the "
                             "model trained without it (experiments/loso_h36m.sh), --converted-windows per sequence")
    args = parser.parse_args()
    conv = args.converted_dir
    # (label, skeleton, converted file, windows per sequence, model file, Human3.6M subject)
    the_sets = [("CMU validation", "cmu", None, args.windows, args.cmu_model, None)]
    the_sets += [(f"S{s} on the CMU skeleton", "cmu", os.path.join(conv, f"h36m_s{s}_as_cmu.npz"),
                  args.converted_windows, args.cmu_model, None) for s in SUBJECTS]
    the_sets += [("S11", "h36m", None, args.windows, None, None),
                 ("CMU validation on the Human3.6M skeleton", "h36m",
                  os.path.join(conv, "cmu_validation_as_h36m.npz"), args.converted_windows, None, None)]
    if args.loso:
        the_sets = [(f"S{k}, left out of its model's training", "h36m", None, args.converted_windows,
                     os.path.join(args.loso, f"s{k}.npz"), k) for k in LOSO_SUBJECTS]
    print("| model | set | windows | metric | " + " | ".join(f"{h} ms" for h in HORIZONS_MS) + " | passes |")
    print("|---" * (len(HORIZONS_MS) + 5) + "|")
    verdicts = {}
    for label, dataset, converted, n, model_path, subject in the_sets:
        if args.only and dataset != args.only:
            continue
        r, total = run(dataset, args.data_dir, n, converted, model_path, subject)
        for metric in ("positions", "angles"):
            ratio = r["default"][metric] / r["plain"][metric]
            ok = bool(np.all(ratio <= TOLERANCE))
            verdicts.setdefault(dataset, []).append(ok)
            print(f"| {dataset} | {label} | {total} | {metric} default (/ plain) | "
                  + " | ".join(f"{v:.4f} ({q:.3f})" for v, q in zip(r["default"][metric], ratio))
                  + f" | {ok} |", flush=True)
            print(f"| {dataset} | {label} | {total} | {metric} plain | "
                  + " | ".join(f"{v:.4f}" for v in r["plain"][metric]) + " | |", flush=True)
    for dataset, oks in verdicts.items():
        print(f"the {dataset} model's default passes on every set: {all(oks)}")


if __name__ == "__main__":
    main()
