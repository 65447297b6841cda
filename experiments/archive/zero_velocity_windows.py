"""Where zero-velocity beats a Human3.6M model on S11, window by window (a diagnosis, not the protocol).

    .venv/bin/python -m experiments.archive.zero_velocity_windows MODEL.npz ACTION [ACTION ...]
        [--data-dir DIR] [--predicted N]

For each action: the protocol's 8-window error of the model (as its file says about mirror
averaging) and of zero-velocity at 80-1000 ms, the same with every Euler difference wrapped to
(-pi, pi] (separates real misses from angles crossing +-pi), and each window's 320 / 400 ms errors
with the size of the last observed frame-to-frame change (sum of |delta| over the joint columns,
6 on: the root's position and rotation left out). --predicted 100 adds the 4000 ms column.

Archived (experiments/archive/, docs/tools.md): its result was not adopted.
"""
import argparse

import numpy as np

from model import protocol
from pvred_blender.core.engine import Engine


def fmt(curve):
    values = protocol.at_report_frames(curve) + ([curve[-1]] if len(curve) > protocol.PREDICTED else [])
    return " ".join(f"{v:.3f}" for v in values)


def main(path, actions, data_dir, n_predicted=protocol.PREDICTED):
    engine = Engine(path)
    windows, _ = protocol.collect_windows("h36m", data_dir, subject=11, actions=actions, n_predicted=n_predicted)
    longest = f" {40 * n_predicted}" if n_predicted > protocol.PREDICTED else ""
    for action, w in windows.items():
        pred = engine.predict_clip(w.observed, n_predicted)
        zero = protocol.baseline_predict("zero_velocity", w.observed, n_predicted)
        print(f"{action} (80 160 320 400 560 1000{longest} ms)")
        for wrap in (False, True):
            label = "wrapped" if wrap else "protocol"
            print(f"  {label:<9} model {fmt(protocol.euler_error(pred, w.target, wrap=wrap))}"
                  f"   zero-velocity {fmt(protocol.euler_error(zero, w.target, wrap=wrap))}")
        for k in range(len(w.observed)):
            m = protocol.at_report_frames(protocol.euler_error(pred[k:k + 1], w.target[k:k + 1]))
            z = protocol.at_report_frames(protocol.euler_error(zero[k:k + 1], w.target[k:k + 1]))
            motion = np.abs(np.diff(w.observed[k, -2:, 6:], axis=0)).sum()
            print(f"  window {k}: 320/400 ms model {m[2]:.3f} {m[3]:.3f}"
                  f"  zero-velocity {z[2]:.3f} {z[3]:.3f}  last-frame motion {motion:.3f}")


if __name__ == "__main__":
    p = argparse.ArgumentParser(usage=__doc__)
    p.add_argument("--data-dir", default="../shared/data")
    p.add_argument("--predicted", type=int, default=protocol.PREDICTED, help="frames to predict (100 = 4 s)")
    p.add_argument("model")
    p.add_argument("actions", nargs="+")
    a = p.parse_args()
    main(a.model, a.actions, a.data_dir, a.predicted)
