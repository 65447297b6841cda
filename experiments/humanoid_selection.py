"""The humanoid model's selection rule (BENCHMARKS.md "A model for any humanoid"), in numpy:
.venv/bin/python -m experiments.humanoid_selection CANDIDATE.npz [...] [--converted-s11 FILE]
[--against MODEL.npz --tolerance 1.02]

Each candidate and the shipped CMU model (or --against): plain inference (no self-check), joint-position error
of the CMU skeleton relative to the root (m) at 80-1000 ms, full history, 32 windows per sequence
(experiments/self_check.py), on (a) CMU validation (all actions) and (b) S11 converted to the CMU
skeleton (experiments/convert_datasets.py h36m cmu ... --subjects 11). Prints the tables, each
candidate's mean over the 12 cells of (error / the CMU model's), the chosen one (the lowest), and
whether it passes: better than the CMU model at every horizon on (b), no more than 3% worse at
any horizon on (a). With --against (a later fine-tune against the shipped humanoid, BENCHMARKS.md
"Playback speeds in training") it passes if its mean ratio is below 1 and no cell's ratio exceeds
--tolerance.
"""
import argparse
import os

import numpy as np

from bench.common import ROOT, data_dir
from experiments.self_check import HORIZONS_MS, MODELS, run

TOLERANCE_A = 1.03


def score(model_path, data_dir, converted, windows):
    a = run("cmu", data_dir, windows, model_path, None, ["full"], plain_only=True)["full"]["plain"]
    b = run("cmu", data_dir, windows, model_path, converted, ["full"], plain_only=True)["full"]["plain"]
    return np.array(a), np.array(b)


def main():
    parser = argparse.ArgumentParser(prog=".venv/bin/python -m experiments.humanoid_selection",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("candidates", nargs="+")
    parser.add_argument("--data-dir", default=data_dir())
    parser.add_argument("--converted-s11", default=os.path.join(ROOT, "runs", "converted", "h36m_s11_as_cmu.npz"))
    parser.add_argument("--windows", type=int, default=32)
    parser.add_argument("--against", help="the model the ratios are taken to (default: the shipped CMU model)")
    parser.add_argument("--tolerance", type=float, help="with --against: the largest ratio of any cell (1.02)")
    args = parser.parse_args()
    if args.tolerance is not None and not args.against:
        parser.error("--tolerance needs --against (the first rule's tolerances are fixed)")
    tolerance = 1.02 if args.tolerance is None else args.tolerance
    baseline = args.against or MODELS["cmu"]
    label = os.path.basename(args.against) if args.against else "shipped CMU model"
    base_a, base_b = score(baseline, args.data_dir, args.converted_s11, args.windows)
    header = "| model | set | " + " | ".join(map(str, HORIZONS_MS)) + " |"
    print(header + "\n" + "|---" * (len(HORIZONS_MS) + 2) + "|")
    print(f"| {label} | (a) CMU validation | " + " | ".join(f"{v:.4f}" for v in base_a) + " |")
    print(f"| {label} | (b) S11 on the CMU skeleton | " + " | ".join(f"{v:.4f}" for v in base_b) + " |")
    scores = []
    for path in args.candidates:
        a, b = score(path, args.data_dir, args.converted_s11, args.windows)
        ra, rb = a / base_a, b / base_b
        mean = float(np.mean(np.concatenate([ra, rb])))
        if args.against:
            passes = bool(mean < 1.0 and np.all(np.concatenate([ra, rb]) <= tolerance))
        else:
            passes = bool(np.all(rb < 1.0) and np.all(ra <= TOLERANCE_A))
        scores.append((mean, path, passes))
        name = os.path.basename(path)
        print(f"| {name} | (a) | " + " | ".join(f"{v:.4f} ({r:.3f})" for v, r in zip(a, ra)) + " |")
        print(f"| {name} | (b) | " + " | ".join(f"{v:.4f} ({r:.3f})" for v, r in zip(b, rb)) + " |")
        print(f"  {name}: mean ratio {mean:.5f}, passes the ship condition: {passes}", flush=True)
    mean, path, passes = min(scores)
    print(f"chosen: {path} (mean ratio {mean:.5f}); passes: {passes}")


if __name__ == "__main__":
    main()
