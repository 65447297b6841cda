"""Markdown tables for BENCHMARKS.md: python -m model.report --dataset h36m --data-dir DIR MODEL.npz ...

Evaluates each model file (numpy engine) and the two baselines on the validation data (S11, or
the held-out CMU training files) and prints one table per predictor, plus a summary table of the
averages and, with --curve, the training curve stored in each model's metadata.
"""
import argparse
import os

import numpy as np

from pvred_blender.core.engine import Engine
from pvred_blender.core.modelfile import load_model

from . import data, protocol
from .evaluate import MIRROR_AVERAGE, PRIMARY_EULER, model_label, rows_at, run
from .tables import render_table

PAPER = {  # paper Tables I-IV and VI-VII, "Ours" rows, on S5 / CMU test (not the data below)
    "h36m": {"walking": [0.20, 0.35, 0.54, 0.59, 0.65, 0.66], "eating": [0.18, 0.32, 0.54, 0.66, 0.76, 1.14],
             "smoking": [0.22, 0.44, 0.81, 0.91, 0.97, 1.42], "discussion": [0.24, 0.60, 0.83, 0.93, 1.29, 1.77]},
}


def evaluate(dataset, data_dir, predictor, windows, n_predicted=protocol.PREDICTED):
    """{action: errors at the report columns} on the validation set (S11, or the held-out CMU files)."""
    split = "validation" if dataset == "cmu" else None
    subject = data.H36M_VALIDATION_SUBJECT if dataset == "h36m" else None
    _, results, _, _ = run(dataset, data_dir, predictor, subject, split, windows, n_predicted, [PRIMARY_EULER[dataset]])
    return rows_at(results[PRIMARY_EULER[dataset]], protocol.report_columns(n_predicted)[1])


ZV_CHECK_MS = 400  # the per-action target: beat zero-velocity on every action up to 400 ms


def zero_velocity_wins(rows, zero_rows, ms):
    """[(action, ms, excess)] where zero-velocity's error is below the model's, up to ZV_CHECK_MS."""
    return [(act, m, r[i] - zero_rows[act][i]) for act, r in rows.items()
            for i, m in enumerate(ms) if m <= ZV_CHECK_MS and r[i] > zero_rows[act][i]]


def markdown_table(rows, ms, corner="action", average=True):
    """A markdown table followed by an empty line."""
    return render_table(rows, ms, corner=corner, markdown=True, average=average) + "\n"


def build_parser():
    p = argparse.ArgumentParser(prog="python -m model.report")
    p.add_argument("--dataset", choices=("h36m", "cmu"), required=True)
    p.add_argument("--data-dir", required=True)
    p.add_argument("--windows", type=int, default=None)
    p.add_argument("--predicted", type=int, default=protocol.PREDICTED)
    p.add_argument("--curve", action="store_true", help="also print each model's training curve")
    p.add_argument("--no-baselines", action="store_true")
    p.add_argument("--curve-png", help="PNG of each model's validation average against training minutes")
    p.add_argument("--only-curves", action="store_true", help="skip the evaluation, print/plot the stored curves")
    p.add_argument("--mirror-average", choices=("model", "on", "off", "both"), default="model",
                   help="models' mirror averaging: as each file says (default), on, off, or a row with and one without")
    p.add_argument("--observed", type=int, default=None,
                   help="give the models only the last N of the 50 observed frames (short clips; not the protocol)")
    p.add_argument("models", nargs="*")
    return p


def make_predictors(a):
    """{row label: predict(observed, n_future)}: each model (per mirror setting), then the baselines."""
    predictors = {}
    settings = [True, False] if a.mirror_average == "both" else [MIRROR_AVERAGE[a.mirror_average]]
    for path in a.models:
        for setting in settings:
            engine = Engine(path, mirror_average=setting)
            label = model_label(path, engine) + (f", {a.observed} observed" if a.observed else "")
            predictors[label] = protocol.observing_last(engine.predict_clip, a.observed)
    if not a.no_baselines:
        for name in protocol.BASELINES:
            predictors[name] = protocol.baseline_predictor(name)
    return predictors


def evaluation_set(a):
    """How the tables' headings name the validation windows."""
    if a.dataset == "h36m":
        count = a.windows or f"{protocol.H36M_WINDOWS} SRNN"
        return f"S{data.H36M_VALIDATION_SUBJECT}, {count} windows per action"
    return f"CMU validation files, {a.windows or protocol.CMU_WINDOWS} windows per action"


def print_zero_velocity_wins(all_rows, ms, where):
    print(f"\n**Where zero-velocity is better, up to {ZV_CHECK_MS} ms** ({where}; model - zero-velocity)\n")
    for name, rows in all_rows.items():
        if name not in protocol.BASELINES:
            cells = zero_velocity_wins(rows, all_rows["zero_velocity"], ms)
            print(f"- {name}: {len(cells)} of {len(rows) * sum(m <= ZV_CHECK_MS for m in ms)} cells"
                  + (": " + ", ".join(f"{act} {m} ms (+{d:.3f})" for act, m, d in cells) if cells else ""))


def print_training_curves(paths):
    for path in paths:
        curve = load_model(path).meta["training"].get("curve", [])
        print(f"\n**Training curve of {os.path.basename(path)}** (validation average at each check)\n")
        # (iteration, minutes) pairs, not a dict: a resumed run may list an iteration twice
        rows = [((str(e["iteration"]), f"{e['seconds'] / 60:.1f}"), e["average"]) for e in curve]
        print(render_table(rows, protocol.REPORT_MS, corner=("iteration", "minutes"), markdown=True))


def main(argv=None):
    a = build_parser().parse_args(argv)
    ms = protocol.report_columns(a.predicted)[0]
    predictors = make_predictors(a)
    where = evaluation_set(a)
    averages, all_rows = {}, {}
    for name, pred in ({} if a.only_curves else predictors).items():
        rows = all_rows[name] = evaluate(a.dataset, a.data_dir, pred, a.windows, a.predicted)
        averages[name] = np.mean(list(rows.values()), axis=0).tolist()
        print(f"\n**{name}** ({where}, {PRIMARY_EULER[a.dataset]} Euler error, radians; columns: ms)\n")
        print(markdown_table(rows, ms))
    if averages:
        print(f"\n**Averages** ({where})\n")
        print(markdown_table(averages, ms, corner="predictor", average=False))
    if "zero_velocity" in all_rows:
        print_zero_velocity_wins(all_rows, ms, where)
    if a.curve:
        print_training_curves(a.models)
    if a.curve_png:
        curve_png(a.models, a.curve_png)
    return 0


def curve_png(paths, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for path in paths:
        training = load_model(path).meta["training"]
        curve = training.get("curve", [])
        if not curve:
            continue
        start = (training.get("init") or {}).get("seconds", 0.0)  # a warm start continues the clock
        minutes = [(start + e["seconds"]) / 60 for e in curve]
        for ax, k in ((axes[0], 0), (axes[1], len(protocol.REPORT_MS) - 1)):  # the first and last column
            ms = protocol.REPORT_MS[k]
            ax.plot(minutes, [e["average"][k] for e in curve], marker="o", ms=3, label=os.path.basename(path))
            ax.set_title(f"validation average at {ms} ms")
            ax.set_xlabel("training wall-clock (minutes, 2 CPU cores shared)")
            ax.set_ylabel("Euler error (radians)")
            ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    from .plots import save_png
    save_png(fig, out)


if __name__ == "__main__":
    from .cli import main_entry
    main_entry(main)
