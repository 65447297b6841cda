"""The seam blend without the hands and toes (core/seam.py, inference setting seam_skip) against
no seam, for a CMU-skeleton model, in numpy:
.venv/bin/python -m experiments.seam_selection --training [--seam-frames 1 2 3 4]
.venv/bin/python -m experiments.seam_selection --seam-frames S [--windows 32] [--converted-windows 8]

The rule (docs/benchmarks/seam.md, "The seam without the hands and toes"): --training scores the
candidates on CMU training windows (4 per file, RandomState(1234)) and picks the largest
seam_frames nowhere more than 0.5% worse than no seam in either metric; without it, the
candidate is verified on CMU validation and on each Human3.6M subject converted to the CMU
skeleton (runs/converted/h36m_sN_as_cmu.npz), each set by itself, at most 1% worse anywhere.
Windows, full history and the two metrics as in experiments.default_vs_plain: joint positions
relative to the root (m) and the protocol's SRNN Euler error, at 80-1000 ms. Every candidate
blends the same network output (one prediction per window, seam 0), as the engine does.
"""
import argparse
import os

import numpy as np

from bench.common import data_dir
from experiments.default_vs_plain import SUBJECTS, TOLERANCE, action_means, both_errors
from experiments.self_check import HORIZONS_MS, ROOT, frames_at_horizons, sequences, windows_of
from model import data
from pvred_blender.core import planning, seam
from pvred_blender.core.engine import Engine

MODEL = os.path.join(ROOT, "pvred_blender", "models", "cmu_extra.npz")
TRAINING_MARGIN = 1.005  # the selection's bound on training windows (the verification's: TOLERANCE)


def hands_and_toes(skeleton):
    """Names of the joints below the wrists and of the toes with what is below them: the joints
    the candidate seam leaves alone."""
    roots = [j for j, name in enumerate(skeleton.joint_names) if name in ("lwrist", "rwrist", "ltoes", "rtoes")]
    below, todo = set(), list(roots)
    while todo:
        j = todo.pop()
        for k in skeleton.children(j):
            below.add(k)
            todo.append(k)
    below |= {j for j in roots if skeleton.joint_names[j].endswith("toes")}
    return tuple(skeleton.joint_names[j] for j in sorted(below))


def scores(engine, seqs, n_windows, candidates, skip):
    """{seam_frames (0 = none): {"positions": (6,), "angles": (6,)}}, each the mean over actions of
    the mean over windows; and the window count."""
    skel, fps = engine.model.skeleton, float(engine.model.meta["fps"])
    context, n_future, frames_at = engine.observed_length, int(round(fps)), frames_at_horizons(fps)
    per_action, total = {}, 0
    for seq, e, window, truth in windows_of(engine, seqs, n_windows):
        observed = window.frames(len(window.times) - context, len(window.times)).clip
        network = engine.predict_clip(observed, n_future)
        truth_joints = seq.frames[e + 1:e + 1 + n_future, 3:].reshape(n_future, -1, 3)
        rows = per_action.setdefault(seq.action, {s: {"positions": [], "angles": []} for s in (0,) + candidates})
        for s in (0,) + candidates:
            joints = planning.predicted_joints(seam.blend(observed, network, skel, s, skip), skel, window)
            for metric, value in both_errors(skel, joints, truth, truth_joints, frames_at).items():
                rows[s][metric].append(value)
        total += 1
    return action_means(per_action), total


def report(label, result, total, candidates, bound):
    """Print each candidate's ratios to no seam; {candidate: within bound everywhere}."""
    ok = {}
    for s in candidates:
        within = True
        for metric in ("positions", "angles"):
            ratio = result[s][metric] / result[0][metric]
            within &= bool(np.all(ratio <= bound))
            print(f"| {label} | {total} | seam {s:g}, {metric} (/ none) | "
                  + " | ".join(f"{v:.4f} ({q:.3f})" for v, q in zip(result[s][metric], ratio)) + " |", flush=True)
        ok[s] = within
    for metric in ("positions", "angles"):
        print(f"| {label} | {total} | no seam, {metric} | " + " | ".join(f"{v:.4f}" for v in result[0][metric])
              + " |", flush=True)
    return ok


def main():
    parser = argparse.ArgumentParser(prog=".venv/bin/python -m experiments.seam_selection",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--data-dir", default=data_dir())
    parser.add_argument("--converted-dir", default=os.path.join(ROOT, "runs", "converted"))
    parser.add_argument("--model", default=MODEL)
    parser.add_argument("--training", action="store_true", help="select on CMU training windows")
    parser.add_argument("--seam-frames", type=float, nargs="+", default=[1, 2, 3, 4])
    parser.add_argument("--windows", type=int, default=32)
    parser.add_argument("--converted-windows", type=int, default=8)
    args = parser.parse_args()
    engine = Engine(args.model, seam_frames=0)
    skip, candidates = hands_and_toes(engine.model.skeleton), tuple(args.seam_frames)
    print("left alone:", ", ".join(skip))
    print("| set | windows | candidate | " + " | ".join(f"{h} ms" for h in HORIZONS_MS) + " |")
    print("|---" * (len(HORIZONS_MS) + 3) + "|")
    if args.training:
        result, total = scores(engine, data.load_cmu(args.data_dir, "train"), 4, candidates, skip)
        ok = report("CMU training", result, total, candidates, TRAINING_MARGIN)
        chosen = max((s for s in candidates if ok[s]), default=None)
        print(f"chosen: {chosen} (the largest within {TRAINING_MARGIN - 1:.1%} of no seam everywhere)")
        return
    the_sets = [("CMU validation", None, args.windows)]
    the_sets += [(f"S{s} on the CMU skeleton", os.path.join(args.converted_dir, f"h36m_s{s}_as_cmu.npz"),
                  args.converted_windows) for s in SUBJECTS]
    passes = []
    for label, converted, n in the_sets:
        result, total = scores(engine, sequences("cmu", args.data_dir, converted), n, candidates, skip)
        passes.append(all(report(label, result, total, candidates, TOLERANCE).values()))
    print(f"passes on every set (at most {TOLERANCE - 1:.0%} worse than no seam anywhere): {all(passes)}")


if __name__ == "__main__":
    main()
