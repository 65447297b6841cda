"""The self-check (pvred_blender/core/selfcheck.py) against plain inference on the validation data,
in numpy (no Blender): .venv/bin/python -m experiments.self_check [--data-dir ../shared/data]
[--windows 32] [--dataset h36m cmu] [--json OUT.json]

Per sequence (S11: all 15 actions, both subactions, even frames at 25 fps; CMU validation: all 8
actions at 60 fps) numpy RandomState(1234) draws --windows ends e where the history and 1 s of
continuation fit. The window is read as the extension reads a rig that plays the data set's own
skeleton: joint exp maps with the root's absolute orientation. History: "full" = the frames the
check asks for (selfcheck.history_frames), "short" = the model's context plus 0.5 s, "clip" = a
0.5 s clip with nothing before it (12 frames at 25 fps, 30 at 60: the context and the check's
whole history). Methods on the
same windows: plain (the shipped inference settings), checked (plain + self-check), Linear
continuation and holding (selfcheck.continuations). Error: joint positions of the model's skeleton
relative to the root (root orientation included), metres, mean over the joints, at 80, 160, 320,
400, 560, 1000 ms (rounded to model frames), then over windows and over actions. Jerk: the
largest root-relative joint-position second difference over the last two observed and the first
JERK_FRAMES predicted frames, metres per frame², mean over windows and actions.
--model FILE: another model file of the data set's skeleton (one --dataset); --converted FILE:
the windows come from a converted data set (experiments/convert_datasets.py, e.g. S11 on the CMU
skeleton) instead of the data set's validation files; --histories: only these histories;
--per-action: each action's rows too.
S5 and the CMU test split are never read.
"""
import argparse
import json
import os

import numpy as np

from bench.common import HORIZONS_MS, ROOT, data_dir, horizon_frames
from model import data
from pvred_blender.core import planning, rotations, selfcheck, skeletons
from pvred_blender.core.engine import Engine

MODELS = {"h36m": os.path.join(ROOT, "pvred_blender", "models", "h36m.npz"),
          "cmu": os.path.join(ROOT, "pvred_blender", "models", "cmu.npz")}
MIN_CONTEXT = 10  # api.MIN_OBSERVED
METHODS = ("plain", "checked", "linear", "hold")
JERK_FRAMES = 30  # predicted frames whose jerk is measured (with the last two observed ones)


def sequences(dataset, data_dir, converted=None, subject=None):
    """The validation sequences: a converted data set's, a Human3.6M subject's (S11 unless another
    training subject is named, for a model that never saw it; never the held-back S5), or CMU
    validation's."""
    if converted:
        return data.load_converted(converted, skeletons.SKELETONS[dataset])
    if dataset == "h36m":
        subject = data.H36M_VALIDATION_SUBJECT if subject is None else int(subject)
        if subject == data.H36M_TEST_SUBJECT:
            raise ValueError(f"S{subject} is held back for independent evaluation")
        return data.load_h36m(data_dir, [subject])
    return data.load_cmu(data_dir, "validation")


def window_ends(rng, n_frames, n_history, n_future, n_windows):
    """The windows' last observed frames in a sequence of n_frames: n_windows drawn uniformly where
    the history and the continuation fit (none where they do not)."""
    lo, hi = n_history - 1, n_frames - 1 - n_future
    return rng.randint(lo, hi + 1, size=n_windows) if hi >= lo else np.zeros(0, dtype=int)


def observed_and_truth(skel, frames, end, n_history, n_future, fps):
    """The observed window ending at frame `end` of dataset-layout frames, read as the extension
    reads the data set's own rig, and the real continuation's root-relative joint positions."""
    both = planning.window_from_clip(skel, frames[end - n_history + 1:end + 1 + n_future], fps)
    truth = selfcheck.relative_positions(skel, rotations.expmap_to_quat(both.joint_expmaps[n_history:]))
    return both.frames(0, n_history), truth


def horizon_errors(skel, positions, truth, frames_at):
    """Mean joint distance (m) of root-relative positions (n, J, 3) to the truth at model frames
    frames_at (1 = the first predicted)."""
    d = np.linalg.norm(positions - truth, axis=-1).mean(axis=-1)
    return d[np.asarray(frames_at) - 1] * skel.units_to_meters


def joint_errors(skel, joints, truth, frames_at):
    """horizon_errors of predicted joint exp maps (n, J, 3), joint 0 the absolute orientation."""
    return horizon_errors(skel, selfcheck.relative_positions(skel, rotations.expmap_to_quat(joints)), truth, frames_at)


def full_history_windows(engine, dataset, data_dir, n_windows, converted=None, subject=None):
    """The full-history protocol's windows for the engine's model on a validation set (sequences):
    windows_of those sequences."""
    return windows_of(engine, sequences(dataset, data_dir, converted, subject), n_windows)


def windows_of(engine, seqs, n_windows, n_history=None):
    """The full-history protocol's windows of sequences for the engine's model: yields (sequence,
    window end, the observed window, the real continuation's root-relative joint positions),
    n_windows drawn per sequence with RandomState(1234), one second of continuation each;
    n_history: observed frames (None: what the self-check reads)."""
    skel, fps = engine.model.skeleton, float(engine.model.meta["fps"])
    n_future = int(round(fps))
    if n_history is None:
        n_history = selfcheck.history_frames(engine.observed_length, fps)
    for seq in seqs:
        rng = np.random.RandomState(1234)
        for e in window_ends(rng, len(seq.frames), n_history, n_future, n_windows):
            window, truth = observed_and_truth(skel, seq.frames, e, n_history, n_future, fps)
            yield seq, e, window, truth


def frames_at_horizons(fps):
    """The model frames (1 = the first predicted) of HORIZONS_MS at the model's rate."""
    return np.array(horizon_frames(fps))


def run(dataset, data_dir, n_windows, model_path=None, converted=None, only=None, plain_only=False):
    engine = Engine(model_path or MODELS[dataset])
    skel, fps = engine.model.skeleton, float(engine.model.meta["fps"])
    context = engine.observed_length
    n_future = int(round(fps))
    frames_at = horizon_frames(fps)
    # label: (frames read, the network's context): a 0.5 s clip has nothing before it
    clip = max(MIN_CONTEXT, int(round(0.5 * fps)))
    histories = {"full": (selfcheck.history_frames(context, fps), context),
                 "short": (context + int(round(0.5 * fps)), context), "clip": (clip, clip)}
    histories = {k: v for k, v in histories.items() if not only or k in only}
    per_action = {h: {} for h in histories}
    per_action_jerk = {h: {} for h in histories}
    weights_seen = {h: [] for h in histories}
    for seq in sequences(dataset, data_dir, converted):
        rng = np.random.RandomState(1234)
        for label, (n_hist, n_context) in histories.items():
            ends = window_ends(rng, len(seq.frames), n_hist, n_future, n_windows)
            if not len(ends):
                continue
            errors = {m: [] for m in METHODS}
            jerks = {m: [] for m in METHODS}
            for e in ends:
                window, truth = observed_and_truth(skel, seq.frames, e, n_hist, n_future, fps)
                p = planning.predict(engine, window, n_context, n_future, None if plain_only else MIN_CONTEXT)
                plain, checked, check = p.plain, p.joints, p.check
                q_last = rotations.expmap_to_quat(window.joint_expmaps[-2:])
                linear, hold = selfcheck.continuations(q_last[0], q_last[1], n_future)
                for name, q in (("plain", rotations.expmap_to_quat(plain)),
                                ("checked", rotations.expmap_to_quat(checked)), ("linear", linear), ("hold", hold)):
                    P = selfcheck.relative_positions(skel, q)
                    errors[name].append(horizon_errors(skel, P, truth, frames_at))
                    # frames -1, 0 (observed), 1, 2, ... (predicted)
                    seam = np.concatenate([selfcheck.relative_positions(skel, q_last), P[:JERK_FRAMES]])
                    jerks[name].append(np.linalg.norm(np.diff(seam, 2, axis=0), axis=-1).max() * skel.units_to_meters)
                if check is not None:
                    weights_seen[label].append(check.weights_for(n_future)[np.array(frames_at) - 1])
            table = per_action[label].setdefault(seq.action, {m: [] for m in METHODS})
            jerk_table = per_action_jerk[label].setdefault(seq.action, {m: [] for m in METHODS})
            for m in METHODS:
                table[m].extend(errors[m])
                jerk_table[m].extend(jerks[m])
    out = {}
    for label, actions in per_action.items():
        out[label] = {m: np.mean([np.mean(a[m], axis=0) for a in actions.values()], axis=0).tolist()
                      for m in METHODS}
        out[label]["mean_weights"] = np.mean(weights_seen[label], axis=0).tolist() if weights_seen[label] else []
        out[label]["jerk"] = {m: float(np.mean([np.mean(a[m]) for a in per_action_jerk[label].values()]))
                              for m in METHODS}
        out[label]["actions"] = len(actions)
        out[label]["per_action"] = {a: {m: np.mean(v[m], axis=0).tolist() for m in METHODS} for a, v in actions.items()}
        out[label]["windows"] = sum(len(a["plain"]) for a in actions.values())
    return out


def main():
    parser = argparse.ArgumentParser(prog=".venv/bin/python -m experiments.self_check",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--data-dir", default=data_dir())
    parser.add_argument("--windows", type=int, default=32)
    parser.add_argument("--dataset", nargs="+", default=["h36m", "cmu"])
    parser.add_argument("--json")
    parser.add_argument("--model")
    parser.add_argument("--converted")
    parser.add_argument("--histories", nargs="+", default=["full", "short", "clip"], choices=("full", "short", "clip"))
    parser.add_argument("--plain-only", action="store_true", help="no self-check (its rows repeat plain)")
    parser.add_argument("--per-action", action="store_true", help="also each action's errors")
    args = parser.parse_args()
    if (args.model or args.converted) and len(args.dataset) != 1:
        parser.error("--model and --converted need one --dataset (the skeleton they are in)")
    results = {}
    for dataset in args.dataset:
        results[dataset] = r = run(dataset, args.data_dir, args.windows, args.model, args.converted, args.histories,
                                        args.plain_only)
        for label in args.histories:
            print(f"\n{dataset}, {label} history, {r[label]['windows']} windows, {r[label]['actions']} actions (m)")
            print("| method | " + " | ".join(str(h) for h in HORIZONS_MS) + " |")
            for m in METHODS:
                print(f"| {m} | " + " | ".join(f"{v:.4f}" for v in r[label][m]) + " |")
            ratio = np.array(r[label]["checked"]) / np.array(r[label]["plain"])
            print("| checked / plain | " + " | ".join(f"{v:.3f}" for v in ratio) + " |")
            print("| jerk (m per frame², frames 0-30) | "
                  + ", ".join(f"{m} {v:.5f}" for m, v in r[label]["jerk"].items()) + " |")
            print("| mean weights (network, linear, hold) | " + " | ".join(
                "%.2f %.2f %.2f" % tuple(w) for w in r[label]["mean_weights"]) + " |")
            if args.per_action:
                for action, errors in r[label]["per_action"].items():
                    for m in METHODS:
                        print(f"| {action}: {m} | " + " | ".join(f"{v:.4f}" for v in errors[m]) + " |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
