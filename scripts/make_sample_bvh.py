"""Write the shipped CMU sample clip as BVH with the CMU BVH conversions' bone names:
    .venv/bin/python -m scripts.make_sample_bvh   ->  pvred_blender/samples/cmu_walking_5.bvh
60 fps (every second frame of the 120 fps clip, as the loaders keep: model/data.py), Zrotation
Yrotation Xrotation channels, CMU units."""
import os

from model import bvh, data
from pvred_blender.core import clips, mapping, skeletons

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

SAMPLES = os.path.join(ROOT, "pvred_blender", "samples")


def main():
    clip = clips.read_clip(os.path.join(SAMPLES, "cmu_walking_5.txt.gz"), skeletons.CMU.n_columns)[::2]
    out = os.path.join(SAMPLES, "cmu_walking_5.bvh")
    fps = data.FPS["cmu"]
    bvh.write_bvh(out, skeletons.CMU, clip, fps, mapping.PRESETS["cmu"]["cmu_bvh"], "ZYX")
    print(f"{out}: {len(clip)} frames at {fps:g} fps")


if __name__ == "__main__":
    main()
