"""Can the self-check lean on holding the pose past 0.3 s where the network is no better? In numpy:
.venv/bin/python -m experiments.archive.hold_blend [--model FILE] [--converted FILE] [--windows 32]

The windows of experiments/self_check.py (CMU skeleton, full history; CMU validation, or with
--converted a converted data set such as S11 on the CMU skeleton). Per window: the checked
prediction (the model file's trust table) with a share a = 0, 0.1, ..., 1 of the network's weight
moved to holding the pose at every horizon, and two things the call could know beforehand:
- rho, the backtests' error ratio network / holding over their horizons 0.32-1 s (the evidence
  the self-check's trust table ignores from 0.32 s on);
- the root's horizontal speed over the last observed 0.5 s (in place or moving).
Prints per action the hold and plain errors, the best fixed share a at 400 ms, the correlation of
rho with each window's best a, and the ratio to the checked prediction (a = 0) of a gate that
moves a share a to holding only in windows whose root moves slower than v0.

Archived (experiments/archive/, docs/tools.md): its result was not adopted.
"""
import argparse
import os

import numpy as np

from bench.common import ROOT, data_dir, horizon_frames
from experiments.self_check import HORIZONS_MS, MIN_CONTEXT, horizon_errors, observed_and_truth, sequences, window_ends
from pvred_blender.core import planning, rotations, selfcheck
from pvred_blender.core.engine import Engine

SHARES = np.linspace(0.0, 1.0, 11)
HUMANOID = os.path.join(ROOT, "pvred_blender", "models", "humanoid.npz")


def measure(model_path, data_dir, converted, n_windows):
    engine = Engine(model_path)
    skel, fps = engine.model.skeleton, float(engine.model.meta["fps"])
    context, n_future = engine.observed_length, int(round(fps))
    frames_at = horizon_frames(fps)
    n_hist, half, long_from = selfcheck.history_frames(context, fps), int(round(0.5 * fps)), int(round(0.32 * fps)) - 1
    rows = {"action": [], "rho": [], "root_speed": [], "errors": []}
    for seq in sequences("cmu", data_dir, converted):
        rng = np.random.RandomState(1234)
        for e in window_ends(rng, len(seq.frames), n_hist, n_future, n_windows):
            window, truth = observed_and_truth(skel, seq.frames, e, n_hist, n_future, fps)
            tests = planning.backtests(engine, window, context, MIN_CONTEXT)
            if tests is None:  # the full history always leaves room for them
                raise RuntimeError(f"{seq.name}: no backtests at frame {e}")
            bt = np.linalg.norm(tests.positions - tests.truth[None], axis=-1).mean(axis=(1, 3))  # (3, H)
            check = planning.check_of(engine, tests)
            plain = engine.predict_clip(window.clip[None, -context:], n_future)[0]
            network = rotations.expmap_to_quat(planning.predicted_joints(plain, skel, window))
            q_last = rotations.expmap_to_quat(window.joint_expmaps[-2:])
            linear, hold = selfcheck.continuations(q_last[0], q_last[1], n_future)
            errors = []
            for a in SHARES:
                w = check.weights_for(n_future).copy()
                moved = a * w[:, 0]
                w[:, 0] -= moved
                w[:, 2] += moved
                P = selfcheck.relative_positions(skel, selfcheck.combine([network, linear, hold], w))
                errors.append(horizon_errors(skel, P, truth, frames_at))
            step = (window.root_positions[-1] - window.root_positions[-half]) * skel.units_to_meters
            rows["action"].append(seq.action)
            rows["rho"].append(bt[0, long_from:].mean() / bt[2, long_from:].mean())
            rows["root_speed"].append(float(np.hypot(step[0], step[2])) / ((half - 1) / fps))  # y is up
            rows["errors"].append(errors)
    return {k: np.array(v) for k, v in rows.items()}


def by_action(actions, x):
    return np.mean([x[actions == a].mean(axis=0) for a in sorted(set(actions))], axis=0)


def report(r):
    act, err = r["action"], r["errors"]  # err (N, shares, horizons)
    base = by_action(act, err[:, 0])
    print("| action | windows | checked at 400 ms | holding at 400 ms | best share a at 400 ms (ratio) "
          "| median rho | median root speed (m/s) |")
    print("|---|---|---|---|---|---|---|")
    for a in sorted(set(act)):
        m = act == a
        curve = err[m, :, 3].mean(axis=0)
        print(f"| {a} | {m.sum()} | {curve[0]:.4f} | {curve[-1]:.4f} | {SHARES[curve.argmin()]:.1f} "
              f"({curve.min() / curve[0]:.3f}) | {np.median(r['rho'][m]):.2f} | {np.median(r['root_speed'][m]):.2f} |")
    print("\nfixed share a moved to holding, ratio to the checked prediction at "
          + ", ".join(map(str, HORIZONS_MS)) + " ms:")
    for i in (1, 3, 5, 10):
        print(f"  a = {SHARES[i]:.1f}: " + " ".join(f"{v:.3f}" for v in by_action(act, err[:, i]) / base))
    for h in (2, 3, 5):
        best = SHARES[err[:, :, h].argmin(axis=1)]
        rho_best = np.corrcoef(r["rho"], best)[0, 1]
        print(f"correlation of rho with each window's best a at {HORIZONS_MS[h]} ms: {rho_best:.3f}")
    print("\ngate: a moved to holding only where the root moved slower than v0 (ratio to the checked prediction):")
    for v0 in (0.2, 0.5):
        slow = r["root_speed"] < v0
        for a in (0.3, 0.5):
            pick = np.where(slow, int(round(a * 10)), 0)
            gated = err[np.arange(len(pick)), pick]
            print(f"  v0 = {v0} m/s ({slow.mean():.0%} of the windows), a = {a}: "
                  + " ".join(f"{v:.3f}" for v in by_action(act, gated) / base))


def main():
    parser = argparse.ArgumentParser(prog=".venv/bin/python -m experiments.archive.hold_blend",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--data-dir", default=data_dir())
    parser.add_argument("--model", default=HUMANOID)
    parser.add_argument("--converted")
    parser.add_argument("--windows", type=int, default=32)
    args = parser.parse_args()
    report(measure(args.model, args.data_dir, args.converted, args.windows))


if __name__ == "__main__":
    main()
