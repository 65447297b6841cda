"""Standard evaluation: python -m model.evaluate --dataset {h36m,cmu} --data-dir DIR
   [--subject S5] (--model FILE | --baseline NAME) [--windows 8|256] [--json OUT] [--dump OUT.npz] [--plot OUT.png]

Human3.6M defaults to the test subject S5 with 8 SRNN windows and the SRNN Euler error; CMU
defaults to the test split with 80 windows and reports both Euler conventions (the official
evaluator's quaternion 'zyx', which the paper's CMU tables use, first). The model runs in the
extension's numpy engine, exactly as shipped.
"""
import argparse
import json
import os

import numpy as np

from pvred_blender.core import skeletons
from pvred_blender.core.atomic import atomic_path, write_text
from pvred_blender.core.engine import Engine
from pvred_blender.core.errors import PVREDError

from . import data, protocol
from .tables import render_table

PRIMARY_EULER = {"h36m": "srnn", "cmu": "zyx"}


MIRROR_AVERAGE = {"model": None, "on": True, "off": False}


def model_label(path, engine):
    skipped = f", not on {len(engine.seam_skip)} joints" if engine.seam_skip else ""
    return os.path.basename(path) + (" (mirror-averaged)" if engine.mirror_average else "") + \
        (f" (seam {engine.seam_frames:g} frames{skipped})" if engine.seam_frames else "")


def parse_subject(text):
    t = str(text).upper().lstrip("S")
    if not t.isdigit():
        raise PVREDError(f"subject {text!r} is not like S5")
    return int(t)


def evaluated_set(dataset, subject=None, split=None):
    """What an evaluation reads by default or as asked: "S5", "CMU test", ..."""
    return f"S{subject or data.H36M_TEST_SUBJECT}" if dataset == "h36m" else f"CMU {split or 'test'}"


def run(dataset, data_dir, predictor, subject=None, split=None, windows=None, n_predicted=protocol.PREDICTED,
        conventions=None):
    wins, skipped = protocol.collect_windows(dataset, data_dir, subject=subject, split=split, n_windows=windows,
                                             n_predicted=n_predicted)
    if not wins:
        hint = "--subject S11" if dataset == "h36m" else "--split validation"
        raise PVREDError(f"{data_dir}: no {dataset} evaluation data for {evaluated_set(dataset, subject, split)} "
                         f"(every action skipped: a held-back set is not there; validate with {hint})")
    results = {}
    preds = None
    for conv in conventions or [PRIMARY_EULER[dataset]]:
        curves, preds = protocol.evaluate_predictor(predictor, wins, conv, n_predicted)
        results[conv] = curves
    return wins, results, preds, skipped


def rows_at(curves, frames):
    """{action: errors at the reported frames} of {action: per-frame error curve}."""
    return {action: protocol.at_report_frames(curve, frames) for action, curve in curves.items()}


def table_text(title, rows, ms=protocol.REPORT_MS):
    """Paper Table I layout: one row per action, milliseconds across, and the average."""
    return title + "\n" + render_table(rows, ms, corner="milliseconds", label_width=18, average=True)


def build_parser():
    p = argparse.ArgumentParser(prog="python -m model.evaluate", description=__doc__.splitlines()[0])
    p.add_argument("--dataset", choices=("h36m", "cmu"), required=True)
    p.add_argument("--data-dir", required=True)
    p.add_argument("--subject", default=None,
                   help=f"Human3.6M subject (default S{data.H36M_TEST_SUBJECT}, the test subject)")
    p.add_argument("--split", default=None, help="CMU split: test (default), validation, train")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--model", help="a pvred_blender model file (.npz)")
    g.add_argument("--baseline", choices=protocol.BASELINES)
    p.add_argument("--windows", type=int, default=None,
                   help=f"windows per action (H3.6M {protocol.H36M_WINDOWS} or 256, CMU {protocol.CMU_WINDOWS})")
    p.add_argument("--predicted", type=int, default=protocol.PREDICTED, help="frames to predict (25 = 1 s; 100 = 4 s)")
    p.add_argument("--observed", type=int, default=None,
                   help="the model sees only the last N of the 50 observed frames (short clips; not the protocol)")
    p.add_argument("--json", help="write the results as JSON")
    p.add_argument("--dump", help="write predictions and ground truth (npz: ACTION/pred, ACTION/gt)")
    p.add_argument("--plot", help="PNG of error against milliseconds, with the baselines")
    p.add_argument("--filmstrip", help="PNG of predicted and real poses of the first window of a few actions")
    p.add_argument("--mirror-average", choices=("model", "on", "off"), default="model",
                   help="average with the mirrored prediction of the mirrored clip: as the model file says "
                        "(default), on, off")
    p.add_argument("--seam-frames", type=float, default=None,
                   help="turn the first predicted frames towards the observed velocity over this many frames "
                        "(pvred_blender/core/seam.py; 0 = the paper's PVRED; default: as the model file says)")
    return p


def make_predictor(a):
    """(predict(observed, n_future), label) of --model (the numpy engine) or --baseline."""
    if not a.model:
        return protocol.baseline_predictor(a.baseline), a.baseline
    engine = Engine(a.model, mirror_average=MIRROR_AVERAGE[a.mirror_average], seam_frames=a.seam_frames)
    if engine.model.skeleton.name != a.dataset:
        raise PVREDError(f"{a.model}: a model of the {engine.model.skeleton.name} skeleton cannot be evaluated "
                         f"on {a.dataset}")
    label = model_label(a.model, engine) + (f", {a.observed} observed" if a.observed else "")
    return protocol.observing_last(engine.predict_clip, a.observed), label


def results_json(a, label, where, n_win, ms, rows, skipped):
    """The --json record; rows {Euler convention: {action: errors at ms}}, the primary one first."""
    conventions = list(rows)
    actions = rows[conventions[0]]
    out = {"dataset": a.dataset, "subject": where, "windows": n_win, "ms": ms, "actions": actions,
           "average": np.mean(list(actions.values()), axis=0).tolist(), "skipped": skipped,
           "euler": conventions[0], "model": label}
    if len(conventions) > 1:
        alt = rows[conventions[1]]
        out["alternate"] = {"euler": conventions[1], "actions": alt,
                            "average": np.mean(list(alt.values()), axis=0).tolist()}
    return out


def write_dump(path, wins, preds):
    arrays = {}
    for act, w in wins.items():
        arrays[f"{act}/pred"] = preds[act]
        arrays[f"{act}/gt"] = w.target
    with atomic_path(path, suffix=".tmp.npz") as temporary:  # np.savez appends .npz to other names
        np.savez(temporary, **arrays)


def main(argv=None):
    a = build_parser().parse_args(argv)
    subject = parse_subject(a.subject) if a.subject else None
    if a.dataset == "cmu" and subject is not None:
        raise PVREDError("--subject is for Human3.6M; CMU uses --split")
    predictor, label = make_predictor(a)
    conventions = ["zyx", "srnn"] if a.dataset == "cmu" else ["srnn"]
    wins, results, preds, skipped = run(a.dataset, a.data_dir, predictor, subject, a.split, a.windows, a.predicted,
                                        conventions)
    n_win = len(next(iter(wins.values())).observed)
    where = evaluated_set(a.dataset, subject, a.split)
    ms, frames = protocol.report_columns(a.predicted)
    rows = {conv: rows_at(results[conv], frames) for conv in conventions}
    for conv in conventions:
        name = {"srnn": "SRNN Euler", "zyx": "official-code quaternion 'zyx' Euler"}[conv]
        print(table_text(f"{label} on {where}, {n_win} windows per action, {name} error (radians)", rows[conv], ms))
        print()
    if skipped:
        print("skipped (data missing, or too short for the horizon): " + ", ".join(skipped))
    if a.json:
        write_text(a.json, json.dumps(results_json(a, label, where, n_win, ms, rows, skipped), indent=1))
    if a.dump:
        write_dump(a.dump, wins, preds)
    if a.plot:
        plot(a, label, results[conventions[0]], wins, conventions[0], a.plot)
    if a.filmstrip:
        draw_filmstrip(a, label, wins, preds, a.filmstrip)
    return 0


def draw_filmstrip(a, label, wins, preds, path):
    """Real (black) and predicted (red) poses, the first window of up to three actions."""
    from .plots import filmstrip
    skel = skeletons.SKELETONS[a.dataset]
    rows = []
    wanted = [x for x in ("walking", "sitting", "smoking", "basketball", "jumping") if x in wins] or list(wins)
    for act in wanted[:3]:
        last = wins[act].observed[0, -1:]
        rows.append((f"{act} real", np.concatenate([last, wins[act].target[0]]), "black"))
        rows.append((f"{act} {label}", np.concatenate([last, preds[act][0]]), "tab:red"))
    every = max(1, a.predicted // 10)
    title = (f"{label}: {a.predicted * protocol.FRAME_MS} ms predicted from {protocol.OBSERVED} observed frames"
             " (first window)")
    filmstrip(path, skel, rows, data.FPS[a.dataset], every=every, title=title)


def plot(a, label, curves, wins, convention, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ms = protocol.FRAME_MS * (np.arange(a.predicted) + 1)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    series = {label: curves}
    for b in protocol.BASELINES:
        if b != label:
            series[b], _ = protocol.evaluate_predictor(protocol.baseline_predictor(b), wins, convention, a.predicted)
    for name, c in series.items():
        ax.plot(ms, np.mean(list(c.values()), axis=0), label=name, lw=2 if name == label else 1.2)
    ax.set_xlabel("milliseconds after the last observed frame")
    ax.set_ylabel(f"mean Euler angle error ({convention}, radians)")
    ax.set_title(f"{a.dataset}: average over {len(curves)} actions")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    from .plots import save_png
    save_png(fig, path, dpi=110)


if __name__ == "__main__":
    from .cli import main_entry
    main_entry(main)
