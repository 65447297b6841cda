"""How well the default call continues the CMU walk on a generated Rigify rig (bpy 5.0, ~30 s):
.venv-bpy50/bin/python -m experiments.rigify_walk [--model NAME]

The scenes of tests/blender/rig_suite.py's Rigify checks (limbs in FK; then the legs in IK with
their IK controls keyed from the FK walk): the walk keyed at the CMU model's 60 fps, its first N
frames kept, extended by 34 (560 ms), and the hip-relative positions of the deform chain compared
with the real frames. Prints the error over holding the pose's at 160, 320, 400, 560 ms, the mean
over four cuts (the walk observed to frame 40, 50, 60 and 66; each cut's too), and the largest
change of any earlier frame. The default call predicts with the model Model Auto gives the rig
(api.foreign_model: cmu_extra), in the checks too; --model: another bundled model's name.
"""
import os
import sys

import bpy
import numpy as np

import pvred_blender
from pvred_blender import api
from tests.blender.blender_helpers import (
    WALK_CUTS,
    cmu_clip,
    continues_the_walk_at,
    key_leg_ik_from_fk,
    rigify_rig,
    set_fps,
    set_switches,
)

pvred_blender.register()
GIVEN = sys.argv[sys.argv.index("--model") + 1] if "--model" in sys.argv else None
MODEL = GIVEN or api.foreign_model()
SETTINGS = {"model": GIVEN} if GIVEN else {}
for legs_in_ik in (False, True):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    set_fps(api.get_model(MODEL).meta["fps"])
    obj = rigify_rig()
    set_switches(obj, 1.0)
    api.keyframe_clip(obj, cmu_clip()[:100], MODEL)
    if legs_in_ik:
        key_leg_ik_from_fk(obj, np.arange(1, 101))
    summaries, ratio, each, moved = continues_the_walk_at(obj, **SETTINGS)
    summary = summaries[-1]
    for last, r in zip(WALK_CUTS, each):
        print(f"  observed to frame {last}: {' '.join(f'{x:.2f}' for x in r)}")
    print(f"{'legs in IK' if legs_in_ik else 'limbs in FK'}: error / holding's at 160, 320, 400, 560 ms "
          f"{' '.join(f'{r:.2f}' for r in ratio)}; earlier frames moved at most {moved[0]:.1e} m")
    print(f"  {summary['report']}")
sys.stdout.flush()
os._exit(0)  # the bpy module can hang in its exit handlers
