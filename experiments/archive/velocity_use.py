"""How much of the last observed velocity a model carries into its first predicted frame.

    .venv/bin/python -m experiments.archive.velocity_use MODEL.npz [MODEL.npz ...] [--subject 1] [--windows 64]

On Human3.6M SRNN windows of one subject: the least-squares slope of the first predicted
per-frame velocity on the last observed one (the data's own slope, true next velocity on last,
is printed as 'data', and that slope times the last velocity as a reference predictor
fitted on these very windows), and the mean absolute error of that first velocity against the truth,
beside zero velocity. Columns 0:6 (root) and frames where any joint jumps by > 0.5 rad (exp-map
flips near pi) are left out. No mirror averaging: the network alone.

Archived (experiments/archive/, docs/tools.md): its result was not adopted.
"""
import argparse
import os
import sys

import numpy as np

from model import protocol
from pvred_blender.core.engine import Engine


def main(argv=None):
    p = argparse.ArgumentParser(prog=".venv/bin/python -m experiments.archive.velocity_use",
                                description=__doc__.splitlines()[0])
    p.add_argument("models", nargs="+")
    p.add_argument("--data-dir", default="../shared/data")
    p.add_argument("--subject", type=int, default=11)
    p.add_argument("--windows", type=int, default=64)
    a = p.parse_args(argv)
    wins, _ = protocol.collect_windows("h36m", a.data_dir, subject=a.subject, n_windows=a.windows)
    obs = np.concatenate([w.observed for w in wins.values()])
    tgt = np.concatenate([w.target for w in wins.values()])
    active = np.std(obs.reshape(-1, obs.shape[-1]), axis=0) > 1e-4
    active[:6] = False
    last = (obs[:, -1] - obs[:, -2])[:, active]
    true = (tgt[:, 0] - obs[:, -1])[:, active]
    smooth = (np.abs(last).max(1) < 0.5) & (np.abs(true).max(1) < 0.5)
    last, true = last[smooth], true[smooth]
    print(f"S{a.subject}, {smooth.sum()} of {len(obs)} windows without a jump > 0.5 rad, {active.sum()} columns")
    print(f"{'predictor':<28}{'slope on last velocity':>24}{'|error| of first velocity':>28}")
    data_slope = (last * true).sum() / (last * last).sum()
    print(f"{'data (true next velocity)':<28}{data_slope:>24.3f}{'':>28}")
    print(f"{'data slope x last velocity':<28}{data_slope:>24.3f}{np.abs(data_slope * last - true).mean():>28.5f}")
    print(f"{'zero velocity':<28}{0.0:>24.3f}{np.abs(true).mean():>28.5f}")
    for path in a.models:
        pred = Engine(path, mirror_average=False).predict_clip(obs, 1)
        first = (pred[:, 0] - obs[:, -1])[:, active][smooth]
        slope = (last * first).sum() / (last * last).sum()
        print(f"{os.path.basename(path):<28}{slope:>24.3f}{np.abs(first - true).mean():>28.5f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
