"""Main job, picture and numbers: python -m demo.score_sample OUT_DIR

Reads OUT_DIR/sample_extended.npz written by demo/sample_scene.py (run in Blender), prints the
error of the keyed prediction against the real continuation of the clip (SRNN Euler, radians,
beside the baselines), and writes OUT_DIR/sample_filmstrip.png: the real motion and the
extended motion, a pose every 160 ms from 0.64 s before the prediction to its end.
"""
import argparse
import os

import numpy as np

from model import protocol
from model.plots import filmstrip
from model.tables import render_table
from pvred_blender.core import skeletons
from pvred_blender.core.errors import PVREDError


def report_frames(n, fps):
    """(milliseconds, 0-based frames) of the standard 80 ... 1000 ms columns that n frames reach."""
    columns = [(ms, int(round(ms * fps / 1000)) - 1) for ms in protocol.REPORT_MS]
    columns = [(ms, f) for ms, f in columns if f < n]
    return [ms for ms, _ in columns], [f for _, f in columns]


def error_rows(model, predicted, real_future, observed, frames):
    """{row label: errors at the report frames} of the keyed prediction and of each baseline."""
    n_future = len(real_future)
    predictions = {"PVRED " + model: predicted}
    for name in protocol.BASELINES:
        predictions[name] = protocol.baseline_predictor(name)(observed[None], n_future)[0]
    return {name: protocol.at_report_frames(protocol.euler_error(p[None], real_future[None], "srnn"), frames)
            for name, p in predictions.items()}


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m demo.score_sample")
    p.add_argument("out")
    a = p.parse_args(argv)
    path = os.path.join(a.out, "sample_extended.npz")
    if not os.path.isfile(path):
        raise PVREDError(f"{path}: not found; run demo/sample_scene.py in Blender first")
    with np.load(path, allow_pickle=False) as z:
        keyed, real, first = z["keyed"], z["real"], int(z["first_predicted"])
        model, blender = str(z["model"]), str(z["blender"])
        fps = float(z["fps"])
    n = len(real) - first
    print(f"Blender {blender}: sample clip extended by {n} frames ({n / fps:.1f} s at {fps:g} fps) with PVRED {model}")
    print("error against the real continuation (SRNN Euler, radians)")
    ms, frames = report_frames(n, fps)
    rows = error_rows(model, keyed[first:first + n], real[first:], real[:first], frames)
    print(render_table(rows, ms, corner="", label_width=22))
    lead, every = int(round(0.64 * fps)), int(round(0.16 * fps))
    png = os.path.join(a.out, "sample_filmstrip.png")
    strip = [("real", real[first - lead:], "black"),
             ("extended (red: predicted)", keyed[first - lead:first + n], "tab:red")]
    filmstrip(png, skeletons.CMU, strip, fps, every=every, first_predicted=lead,
              title=f"PVRED {model} in Blender {blender}: the last 0.6 s observed, then {n / fps:.1f} s predicted")
    print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    from model.cli import main_entry
    main_entry(main)
