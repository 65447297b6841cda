"""Fit the self-check's trust s (pvred_blender/core/selfcheck.py, SHRINK) on training windows, in
numpy: .venv/bin/python -m experiments.fit_self_check [--data-dir ../shared/data] [--windows 16]

Windows: Human3.6M S1, S6, S7, S8, S9 (all actions, both subactions, even frames, 25 fps) and the
CMU training split (all actions, 60 fps); per sequence numpy RandomState(1234) draws --windows
ends with the full history the check reads (selfcheck.history_frames) and 1 s of continuation.
Per window: the check's least-squares weights, then for every s in {0, 0.05, ..., 1} the blended
prediction (selfcheck.combine, as the extension does) and its joint-position error (model
skeleton, relative to the root, metres) at every horizon. Per knot (SHRINK's horizons): the s with
the lowest mean over the two data sets of (error with s) / (error of plain) at that horizon (the
default SHRINK), and per model the s with its own lowest ratio (the model file's table: the
model.export option is printed). Validation (S11, CMU validation) and held-back data
(S5, CMU test) are not read.

--windows-from cmu=FILE.npz [h36m=FILE.npz]: that model's windows come from a converted data set
(experiments/convert_datasets.py, e.g. Human3.6M S1-S9 on the CMU skeleton: motion the CMU model
was not trained on; BENCHMARKS.md "Self-check", seventh version) instead of its training windows.
--model cmu=FILE.npz: fit another model file of that skeleton (e.g. the humanoid model); with
--windows-from cmu=A.npz,B.npz several converted files, and "train" for the data set's own training
windows, are pooled.
Angles too: each window's SRNN Euler error (model.protocol.euler_error) for every s, and per model
the table with angles no worse than plain at any knot (constrained_choice: how cmu_extra.npz's
was chosen, docs/benchmarks/default_per_set.md; --angle-margin M: at most (1 - M) times plain's).
--linear-frames K: the check's Linear candidate
continues the velocity over the last K frame intervals (inference setting
self_check_linear_frames); --no-pooled: only each model's own tables, not SHRINK's.
"""
import argparse

import numpy as np

from bench.common import data_dir
from experiments.default_vs_plain import as_clip
from experiments.self_check import MIN_CONTEXT, MODELS
from model import data
from model.protocol import euler_error
from pvred_blender.core import planning, rotations, selfcheck, skeletons
from pvred_blender.core.engine import Engine

GRID = np.round(np.arange(0.0, 1.0001, 0.05), 2)
KNOTS_S = tuple(k for k, _ in selfcheck.SHRINK)


def training_sequences(dataset, data_dir, sources=("train",)):
    """The windows' sequences: "train" = the data set's own training split, else a converted file."""
    out = []
    for source in sources:
        if source == "train":
            out += data.load_h36m(data_dir, data.H36M_TRAIN_SUBJECTS) if dataset == "h36m" else \
                data.load_cmu(data_dir, "train")
        else:
            out += data.load_converted(source, skeletons.SKELETONS[dataset])
    return out


def errors_by_shrink(dataset, data_dir, n_windows, model_path=None, sources=("train",), linear_frames=1):
    """({"positions": (len(GRID), H) mean joint-position error (m), "angles": (len(GRID), H) mean
    SRNN Euler error (rad)} over the windows, for each s; fps)."""
    engine = Engine(model_path or MODELS[dataset])
    engine.self_check_shrink = None  # the check runs whatever the file trusts: the grid sets s below
    engine.self_check_linear_frames = linear_frames
    skel, fps = engine.model.skeleton, float(engine.model.meta["fps"])
    context, n_future = engine.observed_length, int(round(fps))
    n_hist = selfcheck.history_frames(context, fps)
    total, angles, count = np.zeros((len(GRID), n_future)), np.zeros((len(GRID), n_future)), 0
    for seq in training_sequences(dataset, data_dir, sources):
        hi = len(seq.frames) - 1 - n_future
        if hi < n_hist - 1:
            continue
        rng = np.random.RandomState(1234)
        for e in rng.randint(n_hist - 1, hi + 1, size=n_windows):
            both = planning.window_from_clip(skel, seq.frames[e - n_hist + 1:e + 1 + n_future], fps)
            window = both.frames(0, n_hist)
            p = planning.predict(engine, window, context, n_future, MIN_CONTEXT)
            plain, check, ctx = p.plain, p.check, p.context
            truth_joints = both.joint_expmaps[n_hist:]
            truth = selfcheck.relative_positions(skel, rotations.expmap_to_quat(truth_joints))
            for i, s in enumerate(GRID):
                blended = plain if check is None else \
                    planning.checked_joints(plain, ctx, check, shrink=((0.0, s), (1.0, s)))
                P = selfcheck.relative_positions(skel, rotations.expmap_to_quat(blended))
                total[i] += np.linalg.norm(P - truth, axis=-1).mean(axis=-1) * skel.units_to_meters
                angles[i] += euler_error(as_clip(blended)[None], as_clip(truth_joints)[None])
            count += 1
    print(f"{dataset}: {count} windows from {', '.join(sources)}", flush=True)
    return {"positions": total / count, "angles": angles / count}, fps


def ratio_to_plain(errors, knot, fps):
    """(len(GRID),) error with each s over plain's (s = 0) at the knot's horizon (seconds)."""
    f = max(1, int(round(knot * fps)))
    return errors[:, f - 1] / errors[0, f - 1]


def constrained_choice(errors, fps, margin=0.0):
    """Per knot: (knot, s, position ratio, angle ratio) with the s of the lowest joint-position
    error among those whose angle error is at most (1 - margin) times plain's (s = 0 qualifies
    always)."""
    out = []
    for knot in KNOTS_S:
        pos, ang = ratio_to_plain(errors["positions"], knot, fps), ratio_to_plain(errors["angles"], knot, fps)
        allowed = np.flatnonzero((ang <= 1.0 - margin) | (GRID == 0.0))
        best = allowed[int(np.argmin(pos[allowed]))]
        out.append((knot, float(GRID[best]), float(pos[best]), float(ang[best])))
    return out


def main():
    parser = argparse.ArgumentParser(prog=".venv/bin/python -m experiments.fit_self_check",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--data-dir", default=data_dir())
    parser.add_argument("--windows", type=int, default=16)
    parser.add_argument("--windows-from", nargs="*", default=[], metavar="DATASET=FILE[,FILE]")
    parser.add_argument("--model", nargs="*", default=[], metavar="DATASET=FILE")
    parser.add_argument("--dataset", nargs="+", default=["h36m", "cmu"])
    parser.add_argument("--linear-frames", type=int, default=1,
                        help="the check's Linear candidate continues the velocity over this many last frame "
                             "intervals")
    parser.add_argument("--no-pooled", action="store_true", help="only each model's own choices, not SHRINK's")
    parser.add_argument("--angle-margin", type=float, default=0.0,
                        help="the angle-safe table keeps angles at most (1 - this) times plain's (default 0)")
    args = parser.parse_args()
    sources = {k: tuple(v.split(",")) for k, v in (a.split("=", 1) for a in args.windows_from)}
    models = dict(a.split("=", 1) for a in args.model)
    curves = {d: errors_by_shrink(d, args.data_dir, args.windows, models.get(d), sources.get(d, ("train",)),
                                  args.linear_frames) for d in args.dataset}
    for dataset, (errors, fps) in curves.items():
        own = []
        for knot in KNOTS_S:
            ratio = ratio_to_plain(errors["positions"], knot, fps)
            own.append((knot, float(GRID[int(np.argmin(ratio))]), float(ratio.min())))
        print(f"{dataset}, its own windows: " + ", ".join(f"{k * 1000:.0f} ms s = {s:g} (ratio {r:.3f})"
                                                           for k, s, r in own))
        print(f"  python -m model.export pvred_blender/models/{dataset}.npz OUT.npz --float16 --self-check-shrink "
              + ",".join(f"{k:g}:{s:g}" for k, s, _ in own))
        angle_safe = constrained_choice(errors, fps, args.angle_margin)
        bound = "no worse than plain" if not args.angle_margin else f"at most {1 - args.angle_margin:g} of plain's"
        print(f"{dataset}, angles {bound}: " + ", ".join(
            f"{k * 1000:.0f} ms s = {s:g} (positions {p:.3f}, angles {a:.3f})" for k, s, p, a in angle_safe))
        print("  --self-check-shrink " + ",".join(f"{k:g}:{s:g}" for k, s, _, _ in angle_safe), flush=True)
    if args.no_pooled:
        return
    chosen = []
    for knot in KNOTS_S:
        ratios = []
        for errors, fps in curves.values():
            ratios.append(ratio_to_plain(errors["positions"], knot, fps))
        mean_ratio = np.mean(ratios, axis=0)
        best = int(np.argmin(mean_ratio))
        chosen.append((knot, float(GRID[best])))
        print(f"{knot * 1000:.0f} ms: s = {GRID[best]:.2f}, ratio to plain "
              + ", ".join(f"{d} {r[best]:.3f}" for d, r in zip(curves, ratios))
              + " (s = 1: " + ", ".join(f"{d} {r[-1]:.3f}" for d, r in zip(curves, ratios)) + ")")
    print("SHRINK = (" + ", ".join(f"({k:g}, {s:g})" for k, s in chosen) + ")")


if __name__ == "__main__":
    main()
