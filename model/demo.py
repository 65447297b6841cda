"""Main job, picture and numbers: python -m model.demo OUT_DIR

Reads OUT_DIR/sample_extended.npz written by scripts/sample_scene.py (run in Blender), prints the
error of the keyed prediction against the real continuation of the clip (SRNN Euler, radians,
beside the baselines), and writes OUT_DIR/sample_filmstrip.png: the real motion and the
extended motion, a pose every 160 ms from 0.64 s before the prediction to its end.
"""
import argparse
import os

import numpy as np

from pvred_blender.core import skeletons
from pvred_blender.core.errors import PVREDError

from . import protocol
from .plots import filmstrip


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m model.demo")
    p.add_argument("out")
    a = p.parse_args(argv)
    path = os.path.join(a.out, "sample_extended.npz")
    if not os.path.isfile(path):
        raise PVREDError(f"{path}: not found; run scripts/sample_scene.py in Blender first")
    with np.load(path, allow_pickle=False) as z:
        keyed, real, first, model, blender = z["keyed"], z["real"], int(z["first_predicted"]), str(z["model"]), str(z["blender"])
    n = len(real) - first
    pred, gt, obs = keyed[first:first + n], real[first:], real[:first]
    print(f"Blender {blender}: sample clip extended by {n} frames ({n / 25:.1f} s) with PVRED {model}")
    print("error against the real continuation (SRNN Euler, radians)")
    print(f"{'':<22}" + "".join(f"{ms:>7}" for ms in protocol.REPORT_MS if ms <= 40 * n))
    rows = {"PVRED " + model: pred}
    for b in protocol.BASELINES:
        rows[b] = protocol.baseline_predict(b, obs[None], n)[0]
    for name, r in rows.items():
        curve = protocol.euler_error(r[None], gt[None], "srnn")
        print(f"{name:<22}" + "".join(f"{v:7.3f}" for v in protocol.at_report_frames(curve)))
    lead = 16
    png = os.path.join(a.out, "sample_filmstrip.png")
    filmstrip(png, skeletons.CMU, [("real", real[first - lead:], "black"), ("extended (red: predicted)", keyed[first - lead:first + n], "tab:red")],
              every=4, title=f"PVRED {model} in Blender {blender}: the last 0.6 s observed, then {n / 25:.1f} s predicted",
              first_predicted=lead)
    print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    from .cli import main_entry
    main_entry(main)
