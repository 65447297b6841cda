"""The main job's Blender part: build the sample scene and extend it.

blender -b --factory-startup --python demo/sample_scene.py -- OUT_DIR [--model cmu] [--frames N]

Makes a CMU armature, keys the first 90 frames (1.5 s) of the shipped CMU walking clip in a scene
at the model's frame rate (60 fps for the CMU model: one key per model frame), presses
Extend Motion (through the operator, as a user would), saves OUT_DIR/sample_extended.blend and
writes OUT_DIR/sample_extended.npz (the keyed clip read back, the real continuation, the frame
where the prediction starts) for the picture drawn by `python -m demo.score_sample`.
"""
import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import bpy
import numpy as np

import pvred_blender
from pvred_blender import api
from pvred_blender.core import clips

SAMPLE = os.path.join(ROOT, "pvred_blender", "samples", "cmu_walking_5.txt.gz")
OBSERVED_FRAMES = 90  # keyed context; the model looks at the last 50 of them


def main(argv):
    p = argparse.ArgumentParser(prog="sample_scene.py")
    p.add_argument("out")
    p.add_argument("--model", default="cmu")
    p.add_argument("--frames", type=int, help="frames to extend (default: one second)")
    a = p.parse_args(argv)
    a.out = os.path.abspath(a.out)  # Blender's save operator wants an absolute path
    os.makedirs(a.out, exist_ok=True)
    pvred_blender.register()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    fps = api.get_model(a.model).meta["fps"]
    scene.render.fps, scene.render.fps_base = int(round(fps)), 1.0
    a.frames = a.frames or int(round(fps))
    clip = clips.read_clip(SAMPLE, 117)[::2]
    obj = api.create_armature(a.model, name="Armature")
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    last = api.keyframe_clip(obj, clip[:OBSERVED_FRAMES], a.model, start_frame=1)
    result = bpy.ops.pvred.extend_motion(model=a.model, frames=a.frames)
    if result != {"FINISHED"}:
        raise SystemExit(f"Extend Motion returned {result}")
    scene.frame_start, scene.frame_end = 1, int(last) + a.frames
    blend = os.path.join(a.out, "sample_extended.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    keyed = api.read_clip(obj, a.model, 1, last + a.frames)
    real = clip[:OBSERVED_FRAMES + a.frames]
    np.savez(os.path.join(a.out, "sample_extended.npz"), keyed=keyed, real=real, first_predicted=OBSERVED_FRAMES,
             fps=fps, model=np.array(api.get_model(a.model).name), blender=np.array(bpy.app.version_string))
    print(f"saved {blend}")


if __name__ == "__main__":
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    main(args)
    sys.stdout.flush()
    os._exit(0)
