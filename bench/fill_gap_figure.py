"""README's Fill Gap picture: .venv/bin/python -m bench.fill_gap_figure (writes docs/img/fill_gap.png).

A walk from the CMU validation files with 30 frames cut out at 30 fps: the real motion, Blender's
Bezier curves through the keys left, and Fill Gap's fill, side by side as skeleton filmstrips (a
pose every 3 frames; the keys around the gap in grey). The clips come from bpy 5.0
(.venv-bpy50/bin/python -m bench.inbetween --figure), where Blender evaluates its own curves.
"""
import os
import subprocess
import tempfile

import numpy as np

from bench.common import ROOT
from model import plots
from pvred_blender.core import skeletons

AROUND = 6


def main():
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "clips.npz")
        subprocess.run([os.path.join(ROOT, ".venv-bpy50", "bin", "python"), "-m", "bench.inbetween", "--figure", path],
                       cwd=ROOT, check=True)
        with np.load(path) as z:
            clips = {k.replace("_", " "): z[k] for k in z.files}
    rows = [(name, clip, colour) for (name, clip), colour in zip(clips.items(), ("black", "tab:red", "tab:blue"))]
    plots.filmstrip(os.path.join(ROOT, "docs", "img", "fill_gap.png"), skeletons.CMU, rows, 30.0, every=3,
                    title="A 30-frame gap (1 s at 30 fps) in a CMU walk", first_predicted=AROUND + 1)


if __name__ == "__main__":
    main()
