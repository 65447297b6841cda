"""Main job (until the Blender layer lands): predict the shipped CMU clip's next second.

python -m model.demo [--out out/]  -> prints the error of each predictor against the real
continuation (SRNN Euler, radians) and writes out/demo_errors.png and out/demo_filmstrip.png.
Predictors: the baselines, and every bundled model (pvred_blender/models/*.npz) whose skeleton
is the clip's (CMU).
"""
import argparse
import glob
import os

import numpy as np

from pvred_blender.core import clips, skeletons
from pvred_blender.core.engine import Engine

from . import protocol
from .plots import filmstrip

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SAMPLE = os.path.join(HERE, "pvred_blender", "samples", "cmu_walking_5.txt.gz")


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m model.demo")
    p.add_argument("--out", default=os.path.join(HERE, "out"))
    p.add_argument("--start", type=int, default=40, help="first observed frame (25 fps)")
    a = p.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    clip = clips.read_clip(SAMPLE, skeletons.CMU.n_columns)[::2]
    obs = clip[a.start:a.start + 50]
    real = clip[a.start + 50:a.start + 75]
    predictors = {b: protocol.baseline_predict(b, obs[None], 25)[0] for b in protocol.BASELINES}
    for path in sorted(glob.glob(os.path.join(HERE, "pvred_blender", "models", "*.npz"))):
        eng = Engine(path)
        if eng.model.skeleton.name == "cmu":
            predictors["PVRED " + os.path.basename(path)] = eng.predict_clip(obs, 25)
    if len(predictors) == len(protocol.BASELINES):
        print("(no bundled CMU model yet: baselines only)")
    print(f"sample clip {os.path.basename(SAMPLE)}, frames {a.start}..{a.start + 49} observed at 25 fps; "
          "error against the real next second (SRNN Euler, radians)")
    print(f"{'predictor':<28}" + "".join(f"{ms:>7}" for ms in protocol.REPORT_MS))
    for name, pred in predictors.items():
        curve = protocol.euler_error(pred[None], real[None], "srnn")
        print(f"{name:<28}" + "".join(f"{v:7.3f}" for v in protocol.at_report_frames(curve)))
    best = list(predictors)[-1]
    rows = [("real", np.concatenate([obs[-1:], real]), "black"), (best, np.concatenate([obs[-1:], predictors[best]]), "tab:red")]
    strip = os.path.join(a.out, "demo_filmstrip.png")
    filmstrip(strip, skeletons.CMU, rows, every=4, title=f"last observed frame, then the next second: real vs {best}")
    print(f"wrote {strip}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
