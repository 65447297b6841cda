"""The repeat candidate of the self-check's fifth version (BENCHMARKS.md "Self-check", rejected),
re-measured with its period found in the body's own frame, in numpy:
.venv/bin/python -m experiments.archive.repeat_probe [--model FILE] [--dataset cmu] [--converted FILE] [--windows 8]

Why: the fifth version matched the latest 0.2 s of joint positions against earlier ones with the
root's orientation included, so a walker who turns (Human3.6M's walks go round the room) never
matched its own earlier step, and its repeat came out close to holding the pose. Here the match
ignores the root's orientation (root-local joint positions): the lag L (0.3 to 1.5 s) whose 0.2 s
best matches the latest 0.2 s is the period, and the candidate replays the frames one period ago,
each joint turned by the rotation between the latest pose and the one L frames before it (so a
turning root keeps turning). Not part of the extension: this measures whether it is worth adding.

Windows as experiments/self_check.py (full history, RandomState(1234) per sequence). Printed per
horizon: the errors (metres, model skeleton, root-relative) of the extension's prediction
("checked", the shipped self-check on), of repeat and of holding the pose, mean over windows, and
the ratio repeat / checked on the windows whose best match cost is below a third of the median
cost over lags (the clearly periodic ones) and on the others; then the same per action at 1000 ms.

Archived (experiments/archive/, docs/tools.md): its result was not adopted.
"""
import argparse
import os

import numpy as np

from bench.common import ROOT, data_dir, horizon_frames
from experiments.self_check import HORIZONS_MS, MIN_CONTEXT, horizon_errors, observed_and_truth, sequences, window_ends
from pvred_blender.core import planning, rotations, selfcheck
from pvred_blender.core.engine import Engine

LAGS_S = (0.3, 1.5)
MATCH_S = 0.2
PERIODIC = 1.0 / 3.0  # best match cost over the median cost: below it a window counts as periodic


def repeat_continuation(skeleton, observed, n, fps):
    """(n, J, 4) quaternions replaying the observed frames (T, J, 4; joint 0 the absolute root) one
    period back, and the period's match cost over the median cost (lower: more periodic)."""
    T = len(observed)
    k = max(1, int(round(MATCH_S * fps)))
    lo, hi = max(2, int(round(LAGS_S[0] * fps))), min(int(round(LAGS_S[1] * fps)), T - 1 - k)
    body = observed.copy()
    body[:, 0] = (1.0, 0.0, 0.0, 0.0)  # the root's orientation left out of the match
    P = selfcheck.relative_positions(skeleton, body)
    latest = P[T - 1 - k:]
    lags = np.arange(lo, hi + 1)
    cost = np.array([np.linalg.norm(P[T - 1 - k - L:T - L] - latest, axis=-1).mean() for L in lags])
    L = int(lags[np.argmin(cost)])
    t = np.arange(1, n + 1)
    source = T - L + (t - 1) % L
    turn = rotations.quat_multiply(observed[-1], rotations.quat_conjugate(observed[T - 1 - L]))
    return rotations.quat_multiply(turn[None], observed[source]), float(cost.min() / max(np.median(cost), 1e-12))


def main():
    parser = argparse.ArgumentParser(prog=".venv/bin/python -m experiments.archive.repeat_probe",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--data-dir", default=data_dir())
    parser.add_argument("--model", default=os.path.join(ROOT, "pvred_blender", "models", "humanoid.npz"))
    parser.add_argument("--dataset", default="cmu", choices=("cmu", "h36m"), help="the model's skeleton")
    parser.add_argument("--converted", help="windows from this converted data set instead of the validation files")
    parser.add_argument("--windows", type=int, default=8)
    args = parser.parse_args()
    engine = Engine(args.model)
    skel, fps = engine.model.skeleton, float(engine.model.meta["fps"])
    context, n_future = engine.observed_length, int(round(fps))
    n_hist = selfcheck.history_frames(context, fps)
    frames_at = horizon_frames(fps)
    rows = []  # (action, errors (3, horizons): checked, repeat, hold; periodicity)
    for seq in sequences(args.dataset, args.data_dir, args.converted):
        rng = np.random.RandomState(1234)
        for e in window_ends(rng, len(seq.frames), n_hist, n_future, args.windows):
            window, truth = observed_and_truth(skel, seq.frames, e, n_hist, n_future, fps)
            checked = planning.predict(engine, window, context, n_future, MIN_CONTEXT).joints
            observed = rotations.expmap_to_quat(window.joint_expmaps)
            again, periodicity = repeat_continuation(skel, observed, n_future, fps)
            hold = np.repeat(observed[-1:], n_future, axis=0)
            errors = [horizon_errors(skel, selfcheck.relative_positions(skel, q), truth, frames_at)
                      for q in (rotations.expmap_to_quat(checked), again, hold)]
            rows.append((seq.action, np.array(errors), periodicity))
    E = np.array([r[1] for r in rows])
    periodic = np.array([r[2] for r in rows]) < PERIODIC
    print(f"{os.path.basename(args.model)} on {args.converted or args.dataset + ' validation'}: {len(rows)} windows, "
          f"{periodic.sum()} periodic")
    print("| (m) | " + " | ".join(str(h) for h in HORIZONS_MS) + " |")
    for i, name in enumerate(("checked (the extension)", "repeat", "holding")):
        print(f"| {name} | " + " | ".join(f"{v:.4f}" for v in E[:, i].mean(axis=0)) + " |")
    for label, m in (("periodic", periodic), ("others", ~periodic)):
        if m.any():
            print(f"| repeat / checked, {label} ({m.sum()}) | "
                  + " | ".join(f"{v:.2f}" for v in E[m, 1].mean(axis=0) / E[m, 0].mean(axis=0)) + " |")
    print("1000 ms per action (checked / repeat / holding, m):")
    for action in sorted({r[0] for r in rows}):
        m = np.array([r[0] == action for r in rows])
        c, r, h = E[m][:, :, -1].mean(axis=0)
        print(f"  {action} ({m.sum()}): {c:.3f} / {r:.3f} / {h:.3f}")


if __name__ == "__main__":
    main()
