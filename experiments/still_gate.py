"""Holding still observations (core/planning.py is_still) against the prediction without the gate,
on every validation set by itself, in numpy: .venv/bin/python -m experiments.still_gate
[--windows 32] [--converted-windows 8]

The rule and its result: docs/benchmarks/still_poses.md. Windows and error as in
experiments.self_check (full history, the self-check on, joint positions relative to the root,
m). Sets: CMU validation with the CMU model; each Human3.6M subject converted to the CMU skeleton
(runs/converted/h36m_sN_as_cmu.npz, made by experiments.convert_datasets) with the CMU model; S11
on its own skeleton with the Human3.6M model. The gate changes only the windows it holds, so only
those are predicted (with the gate off, and held): the error over all windows with the gate is
no worse than without it (the rule) whenever it is no worse on the held windows themselves, which
is what the held-window columns show; the last column is the change of the set's error
(experiments.default_vs_plain's default rows, with the same windows, are the set's error with
the gate).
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
from pvred_blender.core import planning
from pvred_blender.core.engine import Engine

SUBJECTS = (1, 6, 7, 8, 9, 11)


def run(dataset, data_dir, n_windows, converted=None):
    """{"gated", "ungated": per-horizon error on the held windows, "held": their count, "windows":
    all windows, "change": what the gate changes the set's error by (m, the mean over actions of
    each action's summed change over its window count: the protocol's averaging)}."""
    engine = Engine(MODELS[dataset])
    skel, fps = engine.model.skeleton, float(engine.model.meta["fps"])
    context, n_future, frames_at = engine.observed_length, int(round(fps)), frames_at_horizons(fps)
    rows, counts, changes = {"gated": [], "ungated": []}, {}, {}
    for seq, _, window, truth in full_history_windows(engine, dataset, data_dir, n_windows, converted):
        counts[seq.action] = counts.get(seq.action, 0) + 1
        changes.setdefault(seq.action, np.zeros(len(HORIZONS_MS)))
        if not planning.is_still(skel, window, fps):
            continue  # the gate leaves it as it was
        errors = {}
        for name, hold in (("gated", True), ("ungated", False)):
            joints = planning.predict(engine, window, context, n_future, MIN_CONTEXT, hold_still=hold).joints
            errors[name] = joint_errors(skel, joints, truth, frames_at)
            rows[name].append(errors[name])
        changes[seq.action] += errors["gated"] - errors["ungated"]
    out = {k: np.mean(v, axis=0) if v else np.zeros(len(HORIZONS_MS)) for k, v in rows.items()}
    change = np.mean([changes[a] / counts[a] for a in counts], axis=0)
    return out | {"held": len(rows["gated"]), "windows": sum(counts.values()), "change": change}


def main():
    parser = argparse.ArgumentParser(prog=".venv/bin/python -m experiments.still_gate",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--data-dir", default=data_dir())
    parser.add_argument("--converted-dir", default=os.path.join(ROOT, "runs", "converted"))
    parser.add_argument("--windows", type=int, default=32, help="per sequence of CMU validation and S11")
    parser.add_argument("--converted-windows", type=int, default=8, help="per converted Human3.6M sequence")
    args = parser.parse_args()
    sets = [("CMU validation (CMU model)", "cmu", None, args.windows)]
    sets += [(f"S{s} on the CMU skeleton (CMU model)", "cmu",
              os.path.join(args.converted_dir, f"h36m_s{s}_as_cmu.npz"), args.converted_windows) for s in SUBJECTS]
    sets.append(("S11 (Human3.6M model)", "h36m", None, args.windows))
    print("| set | windows held | on them, held (/ predicted) at " + " | ".join(f"{h} ms" for h in HORIZONS_MS)
          + " | the set's error changes by (mm) |")
    print("|---" * (len(HORIZONS_MS) + 3) + "|")
    for label, dataset, converted, windows in sets:
        r = run(dataset, args.data_dir, windows, converted)
        ratio = r["gated"] / np.maximum(r["ungated"], 1e-12) if r["held"] else np.ones(len(HORIZONS_MS))
        print(f"| {label} | {r['held']} of {r['windows']} | "
              + " | ".join(f"{g:.4f} ({q:.3f})" for g, q in zip(r["gated"], ratio)) + " | "
              + " ".join(f"{1000 * c:+.3f}" for c in r["change"]) + " |", flush=True)


if __name__ == "__main__":
    main()
