"""Holding still observations (core/planning.py is_still) against the prediction without the gate,
on every validation set by itself, in numpy: .venv/bin/python -m experiments.still_gate
[--windows 32] [--converted-windows 8] [--sets ...]

The rule and its result: docs/benchmarks/still_poses.md. Windows and error as in
experiments.self_check (full history, the self-check on, joint positions relative to the root,
m). Sets: CMU validation with the CMU model; each Human3.6M subject converted to the CMU skeleton
(runs/converted/h36m_sN_as_cmu.npz, made by experiments.convert_datasets) with the CMU model; S11
on its own skeleton with the Human3.6M model. A window the gate holds is predicted a second time
with the gate off, so both errors come from the same windows.
"""
import argparse
import os

import numpy as np

from experiments.self_check import (
    HORIZONS_MS,
    MIN_CONTEXT,
    MODELS,
    ROOT,
    horizon_errors,
    observed_and_truth,
    sequences,
    window_ends,
)
from pvred_blender.core import planning, rotations, selfcheck
from pvred_blender.core.engine import Engine

SUBJECTS = (1, 6, 7, 8, 9, 11)


def without_gate(engine, window, n_context, n_future):
    """The default prediction with the still gate off."""
    limit = planning.STILL_METRES
    planning.STILL_METRES = -1.0
    try:
        return planning.predict(engine, window, n_context, n_future, MIN_CONTEXT).joints
    finally:
        planning.STILL_METRES = limit


def run(dataset, data_dir, n_windows, converted=None):
    """{"gated": per-horizon error, "ungated": ..., "held": windows held, "windows": all}, each
    error the mean over actions of the mean over windows."""
    engine = Engine(MODELS[dataset])
    skel, fps = engine.model.skeleton, float(engine.model.meta["fps"])
    context, n_future = engine.observed_length, int(round(fps))
    n_history = selfcheck.history_frames(context, fps)
    frames_at = [int(round(ms * fps / 1000.0)) for ms in HORIZONS_MS]
    per_action, held, total = {}, 0, 0
    for seq in sequences(dataset, data_dir, converted):
        rng = np.random.RandomState(1234)
        for e in window_ends(rng, len(seq.frames), n_history, n_future, n_windows):
            window, truth = observed_and_truth(skel, seq.frames, e, n_history, n_future, fps)
            p = planning.predict(engine, window, context, n_future, MIN_CONTEXT)
            ungated = without_gate(engine, window, context, n_future) if p.still else p.joints
            held, total = held + p.still, total + 1
            rows = per_action.setdefault(seq.action, {"gated": [], "ungated": []})
            for name, joints in (("gated", p.joints), ("ungated", ungated)):
                positions = selfcheck.relative_positions(skel, rotations.expmap_to_quat(joints))
                rows[name].append(horizon_errors(skel, positions, truth, frames_at))
    out = {k: np.mean([np.mean(a[k], axis=0) for a in per_action.values()], axis=0) for k in ("gated", "ungated")}
    return out | {"held": held, "windows": total}


def main():
    parser = argparse.ArgumentParser(prog=".venv/bin/python -m experiments.still_gate",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--data-dir", default=os.path.join(ROOT, "..", "shared", "data"))
    parser.add_argument("--converted-dir", default=os.path.join(ROOT, "runs", "converted"))
    parser.add_argument("--windows", type=int, default=32, help="per sequence of CMU validation and S11")
    parser.add_argument("--converted-windows", type=int, default=8, help="per converted Human3.6M sequence")
    args = parser.parse_args()
    sets = [("CMU validation (CMU model)", "cmu", None, args.windows)]
    sets += [(f"S{s} on the CMU skeleton (CMU model)", "cmu",
              os.path.join(args.converted_dir, f"h36m_s{s}_as_cmu.npz"), args.converted_windows) for s in SUBJECTS]
    sets.append(("S11 (Human3.6M model)", "h36m", None, args.windows))
    print("| set | windows held | " + " | ".join(f"{h} ms" for h in HORIZONS_MS) + " | passes |")
    print("|---" * (len(HORIZONS_MS) + 3) + "|")
    passes = []
    for label, dataset, converted, windows in sets:
        r = run(dataset, args.data_dir, windows, converted)
        ratio = r["gated"] / r["ungated"]
        passes.append(bool(np.all(ratio <= 1.01)))
        print(f"| {label} | {r['held']} of {r['windows']} | "
              + " | ".join(f"{g:.4f} ({q:.3f})" for g, q in zip(r["gated"], ratio)) + f" | {passes[-1]} |", flush=True)
    print(f"the gate passes its rule on every set: {all(passes)}")


if __name__ == "__main__":
    main()
