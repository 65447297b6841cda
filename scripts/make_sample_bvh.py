"""Write the shipped CMU sample clip as BVH with the CMU BVH conversions' bone names:
    .venv/bin/python scripts/make_sample_bvh.py   ->  pvred_blender/samples/cmu_walking_5.bvh
25 fps (every second frame of the clip), Zrotation Yrotation Xrotation channels, CMU units."""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from model import bvh
from pvred_blender.core import clips, mapping, skeletons

SAMPLES = os.path.join(ROOT, "pvred_blender", "samples")


def main():
    clip = clips.read_clip(os.path.join(SAMPLES, "cmu_walking_5.txt.gz"), skeletons.CMU.n_columns)[::2]
    out = os.path.join(SAMPLES, "cmu_walking_5.bvh")
    bvh.write_bvh(out, skeletons.CMU, clip, 25, mapping.PRESETS["cmu"]["cmu_bvh"], "ZYX")
    print(f"{out}: {len(clip)} frames at 25 fps")


if __name__ == "__main__":
    main()
