"""The licence-clean default model's selection rule (docs/benchmarks/licence_clean_default.md), in
numpy: .venv/bin/python -m experiments.licence_clean_selection CANDIDATE.npz [...]
[--converted-dir runs/converted] [--windows 32] [--converted-windows 8]

Each candidate and the shipped CMU model: plain inference (no self-check), joint-position error
of the CMU skeleton relative to the root (m) at 80-1000 ms, full history (experiments.self_check),
on seven sets, each judged by itself: (a) CMU validation, (b1)-(b6) Human3.6M S1, S6, S7, S8, S9,
S11 each converted to the CMU skeleton (experiments.convert_datasets h36m cmu ... --subjects N).
Prints every cell with its ratio to the CMU model, each candidate's mean ratio over the 42 cells,
the chosen one (the lowest) and whether it passes: no cell more than 1% worse than the CMU model.
"""
import argparse
import os

import numpy as np

from bench.common import data_dir
from experiments.self_check import HORIZONS_MS, MODELS, ROOT, run

SUBJECTS = (1, 6, 7, 8, 9, 11)
TOLERANCE = 1.01


def sets(converted_dir, windows, converted_windows):
    """[(label, converted file or None, windows per sequence)] of the rule's seven sets."""
    return [("(a) CMU validation", None, windows)] + [
        (f"(b) S{s} on the CMU skeleton", os.path.join(converted_dir, f"h36m_s{s}_as_cmu.npz"), converted_windows)
        for s in SUBJECTS]


def score(model_path, data_dir, the_sets):
    """(set label -> per-horizon error) of plain inference."""
    return {label: np.array(run("cmu", data_dir, n, model_path, converted, ["full"], plain_only=True)["full"]["plain"])
            for label, converted, n in the_sets}


def main():
    parser = argparse.ArgumentParser(prog=".venv/bin/python -m experiments.licence_clean_selection",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("candidates", nargs="+")
    parser.add_argument("--data-dir", default=data_dir())
    parser.add_argument("--converted-dir", default=os.path.join(ROOT, "runs", "converted"))
    parser.add_argument("--windows", type=int, default=32)
    parser.add_argument("--converted-windows", type=int, default=8)
    args = parser.parse_args()
    the_sets = sets(args.converted_dir, args.windows, args.converted_windows)
    base = score(MODELS["cmu"], args.data_dir, the_sets)
    print("| model | set | " + " | ".join(f"{h} ms" for h in HORIZONS_MS) + " |")
    print("|---" * (len(HORIZONS_MS) + 2) + "|")
    for label, errors in base.items():
        print(f"| shipped CMU model | {label} | " + " | ".join(f"{v:.4f}" for v in errors) + " |", flush=True)
    scores = []
    for path in args.candidates:
        errors = score(path, args.data_dir, the_sets)
        ratios = np.array([errors[label] / base[label] for label in base])
        name = os.path.basename(path)
        for (label, e), r in zip(errors.items(), ratios):
            print(f"| {name} | {label} | " + " | ".join(f"{v:.4f} ({q:.3f})" for v, q in zip(e, r)) + " |")
        mean, passes = float(ratios.mean()), bool(np.all(ratios <= TOLERANCE))
        scores.append((mean, path, passes))
        print(f"  {name}: mean ratio {mean:.5f}, worst cell {ratios.max():.3f}, passes: {passes}", flush=True)
    mean, path, passes = min(scores)
    print(f"chosen: {path} (mean ratio {mean:.5f}); passes the ship condition: {passes}")


if __name__ == "__main__":
    main()
