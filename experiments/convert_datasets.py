"""One data set's motion on the other's skeleton, through Blender as a user's rig goes (bpy 5.0):
.venv-bpy50/bin/python -m experiments.convert_datasets SOURCE TARGET OUT.npz [--split ...]

SOURCE: h36m, cmu or bvh; TARGET: h36m or cmu. Each dataset sequence (every second frame, model/data.py) is keyed
whole onto the source data set's armature (`api.create_armature`) in a 60 fps scene, and read
back with `api.read_clip(obj, TARGET)`: the target model's automatic mapping from the bone names,
its rest-pose retargeting and its frame rate (Human3.6M 25 fps, CMU 60 fps), exactly what the
extension hands the target model on that armature. Splits:
- h36m: --subjects (default the training subjects 1,6,7,8,9; 11 is the validation subject;
  S5 is refused: it is held back).
- cmu: --split train | validation (the CMU test split is refused: it is held back).
- bvh: every *.bvh or *.bvh.gz file of --bvh-dir (default ../shared/data/train_extra/cmu_cc_base,
  training allowed; external/ is refused: evaluation only), imported by Blender's own importer at
  the file's frame rate and read from its second frame on (the converter of that set may put a
  T-pose on the first frame).
OUT.npz: model.data.save_converted's format (no pickle), each clip (frames, TARGET's columns).
Generated from ../shared/data: keep it under runs/ (ignored),
never commit it. model.train --extra-data reads it (the joint model) and
experiments/fit_self_check.py --windows-from reads it (the self-check's trust, out of sample).
"""
import argparse
import glob
import gzip
import os
import shutil
import sys
import tempfile
import time

import bpy

from bench.common import ROOT, data_dir
from bench.external_motion import import_bvh
from model import data
from pvred_blender import api
from pvred_blender.core.errors import PVREDError

SCENE_FPS = 60  # both data sets' rates divide into it closely enough (25 fps: a key every 2.4 frames)


def source_sequences(source, data_dir, subjects, split):
    if source == "h36m":
        if data.H36M_TEST_SUBJECT in subjects:
            raise PVREDError(f"S{data.H36M_TEST_SUBJECT} is held back: it is never converted")
        return data.load_h36m(data_dir, subjects)
    if split == "test":
        raise PVREDError("the CMU test split is held back: it is never converted")
    return data.load_cmu(data_dir, split)


def convert(seq, source, target):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = SCENE_FPS, 1.0
    obj = api.create_armature(source)
    bpy.context.view_layer.objects.active = obj
    last = api.keyframe_clip(obj, seq.frames, source, start_frame=1)
    return api.read_clip(obj, target, 1, last)


def bvh_sequences(bvh_dir, target):
    """Each BVH file of bvh_dir through Blender's importer, read as the target model reads that rig."""
    if "external" in os.path.normpath(os.path.abspath(bvh_dir)).split(os.sep):
        raise PVREDError(f"{bvh_dir} is evaluation-only motion: it is never converted for training")
    paths = sorted(glob.glob(os.path.join(bvh_dir, "*.bvh")) + glob.glob(os.path.join(bvh_dir, "*.bvh.gz")))
    if not paths:
        raise PVREDError(f"no .bvh or .bvh.gz file in {bvh_dir}")
    with tempfile.TemporaryDirectory() as tmp:
        for path in paths:
            stem = os.path.basename(path).split(".")[0]
            plain = os.path.join(tmp, stem + ".bvh")
            with (gzip.open(path, "rb") if path.endswith(".gz") else open(path, "rb")) as src, \
                    open(plain, "wb") as dst:
                shutil.copyfileobj(src, dst)
            obj = import_bvh(plain)
            first, last = (int(round(f)) for f in obj.animation_data.action.curve_frame_range)
            yield data.Sequence(stem, stem.split("_")[0], api.read_clip(obj, target, first + 1, last))


def main(argv=None):
    p = argparse.ArgumentParser(prog=".venv-bpy50/bin/python -m experiments.convert_datasets",
                                description=__doc__.split("\n")[0])
    p.add_argument("source", choices=("h36m", "cmu", "bvh"))
    p.add_argument("target", choices=("h36m", "cmu"))
    p.add_argument("out")
    p.add_argument("--data-dir", default=data_dir())
    p.add_argument("--subjects", default=",".join(map(str, data.H36M_TRAIN_SUBJECTS)))
    p.add_argument("--split", default="train")
    p.add_argument("--bvh-dir", default=os.path.join(ROOT, "..", "shared", "data", "train_extra", "cmu_cc_base"))
    p.add_argument("--limit", type=int, default=None, help="convert only the first N sequences (a quick look)")
    a = p.parse_args(argv)
    if a.source == a.target:
        raise SystemExit("source and target must differ")
    start = time.perf_counter()
    converted = []
    if a.source == "bvh":
        for seq in bvh_sequences(a.bvh_dir, a.target):
            converted.append(seq)
            print(f"{len(converted)} {seq.name}: {len(seq.frames)} frames ({time.perf_counter() - start:.0f} s)",
                  flush=True)
            if a.limit and len(converted) >= a.limit:
                break
        data.save_converted(a.out, converted)
        print(f"wrote {a.out}: {len(converted)} sequences, {time.perf_counter() - start:.0f} s")
        return
    subjects = [int(s) for s in a.subjects.split(",") if s]
    sequences = source_sequences(a.source, a.data_dir, subjects, a.split)[:a.limit]
    for i, seq in enumerate(sequences):
        converted.append(data.Sequence(seq.name, seq.action, convert(seq, a.source, a.target)))
        print(f"{i + 1}/{len(sequences)} {seq.name}: {len(seq.frames)} -> {len(converted[-1].frames)} frames "
              f"({time.perf_counter() - start:.0f} s)", flush=True)
    data.save_converted(a.out, converted)
    print(f"wrote {a.out}: {len(converted)} sequences, {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    try:
        main()
    except PVREDError as err:
        print(f"error: {err}", file=sys.stderr)
        sys.stdout.flush()
        os._exit(1)
    sys.stdout.flush()
    os._exit(0)  # the bpy module can hang in its exit handlers
