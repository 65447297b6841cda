"""Long extensions on the validation walks (numpy, about 2 min):
.venv/bin/python -m bench.long_extension [--windows 8] [--seconds 30] [--json OUT.json]

Each bundled model on its data set's validation walking motion (CMU validation walking and
running files; Human3.6M S11 walking, walkingtogether and walkingdog): windows drawn per sequence
with RandomState(bench.common.SEED), the history an extension of that length reads
(core/longrun.HISTORY_SECONDS), extended by --seconds as Extend Motion plans it, against the
network's own long run (no fallback). Per method:
- out of range: the share of predicted frames with a non-root joint turned further from its rest
  (the angle of its rotation) than anywhere in the model's training data or in the window's
  observed motion, by more than MARGIN_DEG, and the largest excess (deg);
- speed: the root's mean ground speed over the extension over the observed one (last second),
  for the windows that loop (holding slows the root to a stop, by design);
- turn rate: the heading's mean turn over the extension (deg/s, unwrapped), less the observed
  one over the last second;
- error: root-relative joint positions against the real motion (m) at 2, 4 and 8 s, where the
  sequence goes on that long, with holding the last observed pose and Linear continuation (every
  joint at its last angular velocity, as Blender's Linear extrapolation) beside.
"""
import argparse
import json
import os

import numpy as np

from bench.common import ROOT, SEED, data_dir
from model import data
from pvred_blender.core import longrun, planning, rootmotion, rotations, selfcheck, skeletons
from pvred_blender.core.engine import Engine

H36M_WALKS = ("walking", "walkingtogether", "walkingdog")
# set: (what it is, the model, the actions)
SETS = {"cmu": ("CMU validation walking and running, CMU model", "cmu", ("walking", "running")),
        "h36m": ("S11 walks (walking, walkingtogether, walkingdog), Human3.6M model", "h36m", H36M_WALKS),
        "s11_on_cmu": ("S11 walks converted to the CMU skeleton (runs/converted/h36m_s11_as_cmu.npz), CMU model",
                       "cmu", H36M_WALKS)}
CONVERTED = os.path.join(ROOT, "runs", "converted", "h36m_s11_as_cmu.npz")
ERROR_SECONDS = (2, 4, 8)
MARGIN_DEG = 5.0


def joint_angles(expmaps):
    """The angle (rad, 0..pi) of each non-root joint's rotation: (..., J - 1)."""
    return longrun.rotation_angles(np.asarray(expmaps)[..., 1:, :])


def training_range(model, folder):
    """Per non-root joint: the largest angle of its rotation over the model's training data."""
    if model == "cmu":
        seqs = data.load_cmu(folder, "train")
    else:
        seqs = data.load_h36m(folder, [1, 6, 7, 8, 9])
    frames = np.concatenate([s.frames[:, 3:] for s in seqs])
    return joint_angles(frames.reshape(len(frames), -1, 3)).max(axis=0)


def sequences(name, folder):
    _, model, actions = SETS[name]
    if name == "s11_on_cmu":
        return [s for s in data.load_converted(CONVERTED, skeletons.CMU) if s.action in actions]
    if model == "cmu":
        return data.load_cmu(folder, "validation", actions=actions)
    return data.load_h36m(folder, [data.H36M_VALIDATION_SUBJECT], actions=actions)


def turn_rate(orientations, fps):
    """The heading's mean turn (deg/s, unwrapped, its size) over frames of orientations."""
    h = np.unwrap(rootmotion.heading(orientations))
    return abs(float(np.degrees(h[-1] - h[0]))) * fps / max(len(h) - 1, 1)


def ground_speed(positions, fps, up=1):
    steps = np.diff(positions, axis=0)
    steps[:, up] = 0.0
    return np.linalg.norm(steps, axis=-1).mean() * fps


def measure(engine, window, n_model, trained):
    """{method: metrics} for one observed window."""
    skel, fps = engine.model.skeleton, float(engine.model.meta["fps"])
    context = engine.observed_length
    plain = planning.predict(engine, window, min(context, len(window.times)), n_model).plain
    settled, fallback, speed = longrun.settle(skel, window.joint_expmaps, plain, fps)
    seen = window.frames(len(window.times) - min(context, len(window.times)), len(window.times))
    out = {"fallback": fallback.kind if fallback else None}
    observed_speed = ground_speed(window.root_positions[-int(fps) - 1:], fps) * skel.units_to_meters
    observed_rate = turn_rate(window.root_orientations[-int(fps) - 1:], fps)
    limit = np.maximum(trained, joint_angles(window.joint_expmaps).max(axis=0)) + np.radians(MARGIN_DEG)
    for name, joints, factor in (("network", plain, None), ("default", settled, speed)):
        excess = np.maximum(joint_angles(joints) - limit, 0.0)
        positions = planning.predicted_root(seen, joints[:, 0], fps, factor)
        looping = name == "network" or (fallback is not None and fallback.kind == "loop")
        past = int(round(longrun.NETWORK_SECONDS * fps))  # frames past the measured horizon
        out[name] = {"out_of_range": float((excess.max(axis=1) > 0.0).mean()),
                     "out_of_range_past_horizon": float((excess[past:].max(axis=1) > 0.0).mean()),
                     "max_excess_deg": float(np.degrees(excess.max())),
                     "speed_ratio": float(ground_speed(positions, fps) * skel.units_to_meters / observed_speed)
                     if observed_speed > 0.05 and looping else None,
                     "turn_rate_excess": float(turn_rate(rotations.expmap_to_rotmat(joints[:, 0]), fps)
                                               - observed_rate)}
    return out, settled, plain


def errors(skel, joints, truth_joints, frames_at):
    P = selfcheck.relative_positions(skel, rotations.expmap_to_quat(joints))
    T = selfcheck.relative_positions(skel, rotations.expmap_to_quat(truth_joints))
    return {s: float(np.linalg.norm(P[f - 1] - T[f - 1], axis=-1).mean() * skel.units_to_meters)
            for s, f in frames_at.items() if f <= len(T)}


def run_set(name, folder, n_windows, seconds):
    model = SETS[name][1]
    engine = Engine(os.path.join(ROOT, "pvred_blender", "models", f"{model}.npz"))
    skel, fps = engine.model.skeleton, float(engine.model.meta["fps"])
    trained = training_range(model, folder)
    n_model = int(round(seconds * fps))
    frames_at = {s: int(round(s * fps)) for s in ERROR_SECONDS}
    rows, errs = [], {m: {s: [] for s in ERROR_SECONDS} for m in ("network", "default", "hold", "linear")}
    for seq in sequences(name, folder):
        rng = np.random.RandomState(SEED)
        # the history an extension reads, or as much of it as the sequence has (CMU's validation
        # files are 1.3-2.8 s long), ending in the sequence's last fifth or later
        n_history = min(int(round(longrun.HISTORY_SECONDS * fps)), int(0.8 * len(seq.frames)))
        for end in rng.randint(n_history - 1, len(seq.frames), size=n_windows):
            both = planning.window_from_clip(skel, seq.frames[end - n_history + 1:], fps)
            window = both.frames(0, n_history)
            row, settled, plain = measure(engine, window, n_model, trained)
            rows.append(row)
            truth = both.joint_expmaps[n_history:]
            held = np.repeat(window.joint_expmaps[-1:], n_model, axis=0)
            last_two = rotations.expmap_to_quat(window.joint_expmaps[-2:])
            linear = rotations.quat_to_expmap(selfcheck.continuations(last_two[0], last_two[1], n_model)[0])
            for name, joints in (("network", plain), ("default", settled), ("hold", held), ("linear", linear)):
                for s, e in errors(skel, joints, truth, frames_at).items():
                    errs[name][s].append(e)
    return summarise(rows, errs)


def summarise(rows, errs):
    out = {"windows": len(rows), "loops": sum(r["fallback"] == "loop" for r in rows)}
    for name in ("network", "default"):
        values = [r[name] for r in rows]
        speeds = [v["speed_ratio"] for v in values if v["speed_ratio"] is not None]
        out[name] = {"out_of_range_frames": float(np.mean([v["out_of_range"] for v in values])),
                     "out_of_range_past_horizon": float(np.mean([v["out_of_range_past_horizon"] for v in values])),
                     "max_excess_deg": float(np.max([v["max_excess_deg"] for v in values])),
                     "speed_ratio_range": [float(np.min(speeds)), float(np.max(speeds))] if speeds else None,
                     "turn_rate_excess_deg_s": float(np.max([v["turn_rate_excess"] for v in values]))}
    out["errors_m"] = {name: {str(s): (float(np.mean(v)), len(v)) for s, v in by.items() if v}
                       for name, by in errs.items()}
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--windows", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--sets", nargs="+", default=list(SETS), choices=list(SETS))
    ap.add_argument("--json")
    a = ap.parse_args()
    results = {}
    for name in a.sets:
        r = results[name] = run_set(name, data_dir(), a.windows, a.seconds)
        print(f"{name}: {SETS[name][0]}, {r['windows']} windows, {a.seconds:g} s each; "
              f"{r['loops']} eased into a loop, the others into holding")
        for name in ("network", "default"):
            m = r[name]
            speed = "-" if m["speed_ratio_range"] is None else "%.2f-%.2f" % tuple(m["speed_ratio_range"])
            print(f"  {name:<8} frames out of the training range {m['out_of_range_frames']:6.1%} (past 1 s "
                  f"{m['out_of_range_past_horizon']:6.1%}), largest excess "
                  f"{m['max_excess_deg']:6.1f} deg; speed / observed {speed}; turn rate - observed at most "
                  f"{m['turn_rate_excess_deg_s']:6.1f} deg/s")
        for name, by in r["errors_m"].items():
            print(f"  error {name:<8} " + "  ".join(f"{s} s: {e:.3f} m ({n})" for s, (e, n) in by.items()))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
