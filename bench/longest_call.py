"""The largest extension one call accepts (api.MAX_SECONDS of scene time at 60 fps, the CMU
armature and the bundled CMU model), in bpy 5.0: its time and the process's peak memory.
.venv-bpy50/bin/python -m bench.longest_call [OUT.json]
"""
import json
import os
import resource
import sys
import time

import bpy

from bench.common import ROOT
from pvred_blender import api
from pvred_blender.core import clips

bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = 60, 1.0
obj = api.create_armature("cmu")
bpy.context.view_layer.objects.active = obj
clip = clips.read_clip(os.path.join(ROOT, "pvred_blender", "samples", "cmu_walking_5.txt.gz"), 117)[::2][:60]
api.keyframe_clip(obj, clip, "cmu")
frames = int(api.MAX_SECONDS * 60)
start = time.perf_counter()
summary = api.extend_motion(obj, frames, model="cmu")
result = {"frames": frames, "keyed_frames": summary["keyed_frames"], "bones": summary["bones"],
          "seconds": time.perf_counter() - start,
          "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
print(json.dumps(result))
if len(sys.argv) > 1:
    with open(sys.argv[1], "w") as f:
        json.dump(result, f)
sys.stdout.flush()
os._exit(0)  # the bpy module can hang in its exit handlers
