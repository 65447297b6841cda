"""What the Blender suites (suite.py, rig_suite.py, ux_suite.py, undo_check.py) and the experiments
that rebuild their scenes share: the inputs, scene builders, assertions and the runner.

Imported inside real Blender (3.4 executable, 4.5 and 5.0 bpy modules), with the repository on
sys.path (each suite puts it there; `python -m` from the repository root does too).
Inputs (environment): PVRED_TEST_CMU_MODEL, PVRED_TEST_H36M_MODEL (small random-weight model
files made by the test runner), PVRED_TEST_H36M_CLIP (a Human3.6M file of ../shared/data; may be
missing: its checks skip, or fail with PVRED_REQUIRE_DATA=1), PVRED_TEST_TMP (a scratch folder),
PVRED_TEST_BVH_DIR, PVRED_TEST_BVH_MODEL, PVRED_TEST_BVH_CLIP (BVH files, a small model trained on
them, the last file's clip as the trainer reads it).
"""
import json
import math
import os
import sys
import traceback

import bpy
import numpy as np

import pvred_blender
from pvred_blender import api, compat, rig
from pvred_blender.core import clips, rigify_layout, skeletons
from pvred_blender.core.errors import PVREDError
from tests.paths import ROOT, data_required, missing_data_message

CMU_MODEL = os.environ.get("PVRED_TEST_CMU_MODEL")
H36M_MODEL = os.environ.get("PVRED_TEST_H36M_MODEL")
H36M_CLIP = os.environ.get("PVRED_TEST_H36M_CLIP", "")
TMP = os.environ.get("PVRED_TEST_TMP", "/tmp")
SAMPLE = os.path.join(ROOT, "pvred_blender", "samples", "cmu_walking_5.txt.gz")
SAMPLE_BVH = os.path.join(ROOT, "pvred_blender", "samples", "cmu_walking_5.bvh")
BVH_DIR = os.environ.get("PVRED_TEST_BVH_DIR", "")      # BVH files a small model was trained on
BVH_MODEL = os.environ.get("PVRED_TEST_BVH_MODEL", "")  # that model
BVH_CLIP = os.environ.get("PVRED_TEST_BVH_CLIP", "")    # the last file's clip as pybvh reads it (dataset layout)


class Skip(Exception):
    pass


def have_h36m_clip():
    """Whether the Human3.6M clip is there; with PVRED_REQUIRE_DATA=1 a missing one is a failure."""
    if os.path.isfile(H36M_CLIP):
        return True
    if data_required():
        raise AssertionError(missing_data_message(f"no Human3.6M clip at {H36M_CLIP or '(none given)'}"))
    return False


def need_h36m_clip():
    """The Human3.6M clip's path; Skip without it (a failure with PVRED_REQUIRE_DATA=1)."""
    if not have_h36m_clip():
        raise Skip(f"no Human3.6M data ({H36M_CLIP or 'no clip given'})")
    return H36M_CLIP


# ---------------------------------------------------------------- scenes

def cmu_clip():
    """The shipped CMU walk as the loaders keep it: every second frame, at the CMU model's fps."""
    return clips.read_clip(SAMPLE, 117)[::2]


def cmu_fps():
    """The CMU model's frame rate (60): a scene at this rate keys one model frame per scene frame."""
    return api.get_model(CMU_MODEL).meta["fps"]


def set_fps(fps):
    bpy.context.scene.render.fps = int(round(fps))
    bpy.context.scene.render.fps_base = 1.0


def cmu_rig(n=80, fps=None):
    set_fps(fps or cmu_fps())
    obj = api.create_armature(CMU_MODEL)
    bpy.context.view_layer.objects.active = obj
    last = api.keyframe_clip(obj, cmu_clip()[:n], CMU_MODEL, start_frame=1)
    return obj, last


def import_bvh(path):
    try:
        r = bpy.ops.import_anim.bvh(filepath=path, update_scene_fps=True, update_scene_duration=True)
    except RuntimeError as err:
        if "'rU'" in str(err) and bpy.app.version < (4, 0, 0):  # a known, documented limitation
            raise Skip("Debian's Blender 3.4 BVH importer fails on Python 3.11 (open(..., 'rU')); "
                       "the bpy 4.5 and 5.0 builds run this") from None
        raise
    assert r == {"FINISHED"}, r
    return bpy.context.active_object


def build_rig(spec, name="Rig"):
    """An armature from a rigs.py spec [(name, parent, head, tail, roll)]."""
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    for bone, parent, head, tail, roll in spec:
        eb = arm.edit_bones.new(bone)
        eb.head, eb.tail, eb.roll = head.tolist(), tail.tolist(), roll
        if parent is not None:
            eb.parent = arm.edit_bones[parent]
    bpy.ops.object.mode_set(mode="OBJECT")
    return obj


# ---------------------------------------------------------------- curves and poses

def snapshot(obj):
    """Every F-curve of the object's action as {(path, index): keyframe array} (to compare before and after)."""
    out = {}
    for fc in compat.action_fcurves(obj):
        n = len(fc.keyframe_points)
        co = np.empty(2 * n, dtype=np.float32)
        fc.keyframe_points.foreach_get("co", co)
        out[(fc.data_path, fc.array_index)] = co
    return out


def all_curves():
    out = {}
    for ob in bpy.data.objects:
        for k, v in snapshot(ob).items():
            out[(ob.name,) + k] = v
    return out


def same_curves(a, b):
    assert a.keys() == b.keys(), set(a) ^ set(b)
    for k in a:
        assert a[k].shape == b[k].shape and np.array_equal(a[k], b[k], equal_nan=True), k


def quat_close(q1, q2, tol):
    d = np.minimum(np.abs(q1 - q2).max(-1), np.abs(q1 + q2).max(-1))
    assert d.max() < tol, d.max()


def world_heads(obj, bone_names):
    return np.array([tuple(obj.matrix_world @ obj.pose.bones[n].head) for n in bone_names])


def evaluated_pose(obj, frames):
    """World matrices of every pose bone at the given (fractional) frames: (frames, bones, 4, 4)."""
    scene = bpy.context.scene
    out = []
    for t in frames:
        scene.frame_set(int(math.floor(t)), subframe=float(t - math.floor(t)))
        out.append([np.array(obj.matrix_world @ pb.matrix) for pb in obj.pose.bones])
    return np.array(out)


def angles_between(ra, rb):
    """Degrees between rotation matrices (..., 3, 3), columns normalised (bone scale is not a
    turn). ||R1 - R2|| = 2 sqrt(2) sin(angle / 2) is well conditioned at small angles, where the
    arccos of the trace turns Blender's float32 rounding into 0.07 degrees."""
    ra, rb = (np.asarray(m, np.float64) for m in (ra, rb))
    ra = ra / np.linalg.norm(ra, axis=-2, keepdims=True)
    rb = rb / np.linalg.norm(rb, axis=-2, keepdims=True)
    sin_half = np.linalg.norm(ra - rb, axis=(-2, -1)) / (2 * np.sqrt(2))
    return np.degrees(2 * np.arcsin(np.clip(sin_half, 0, 1)))


def pose_change(a, b):
    """(largest rotation change in degrees, largest translation change in metres) between poses."""
    deg = angles_between(a[..., :3, :3], b[..., :3, :3])
    return float(deg.max()), float(np.abs(a[..., :3, 3] - b[..., :3, 3]).max())


# ---------------------------------------------------------------- assertions

def refused(call, message):
    """call() must raise one line holding `message` (PVREDError, or the RuntimeError an operator
    raises) and change no F-curve of any object."""
    before = all_curves()
    try:
        call()
    except (PVREDError, RuntimeError) as err:
        text = str(err)
        assert message in text, (message, text)
        assert "\n" not in text.strip(), text
    else:
        raise AssertionError(f"no error for {message!r}")
    same_curves(before, all_curves())


def old_frames_stay(obj, extend, first, end, takes=(), frames=None):
    """extend() must leave every bone's evaluated pose at every quarter frame from first to end
    (or at `frames`) as it was (0.01 degrees, 0.1 mm), and every other action in `takes` playing
    as it did."""
    quarter = np.arange(first, end + 1e-9, 0.25) if frames is None else frames
    before = evaluated_pose(obj, quarter)
    own = obj.animation_data.action
    takes_before = []
    for take in takes:
        obj.animation_data.action = take
        takes_before.append(evaluated_pose(obj, quarter))
    obj.animation_data.action = own
    result = extend()
    deg, m = pose_change(before, evaluated_pose(obj, quarter))
    assert deg < 0.01 and m < 1e-4, (deg, m)
    for take, was in zip(takes, takes_before):
        obj.animation_data.action = take
        deg, m = pose_change(was, evaluated_pose(obj, quarter))
        assert deg < 0.01 and m < 1e-4, (take.name, deg, m)
    obj.animation_data.action = own
    return result


# ---------------------------------------------------------------- Rigify (rig_suite.py, experiments/rigify_walk.py)

def rigify_rig():
    """A rig generated by the bundled Rigify add-on from its human meta-rig (the meta-rig removed)."""
    import addon_utils
    addon_utils.enable("rigify", default_set=True)
    bpy.ops.object.armature_human_metarig_add()
    meta = bpy.context.active_object
    bpy.ops.pose.rigify_generate()
    obj = bpy.data.objects["rig"]
    bpy.data.objects.remove(meta)
    bpy.context.view_layer.objects.active = obj
    return obj


def set_switches(obj, value, limbs=("left arm", "right arm", "left leg", "right leg")):
    for limb in limbs:
        obj.pose.bones[rigify_layout.LIMB_SWITCHES[limb]][rigify_layout.SWITCH] = value
    obj.update_tag()  # a custom property set from Python does not re-run the drivers reading it
    bpy.context.view_layer.update()


def deform_heads(obj, frames):
    """World heads of the deform chain the extension maps (frames, bones, 3)."""
    names = rig.retarget_for(obj, skeletons.H36M).rig.names
    out = []
    bpy.context.scene.frame_set(int(frames[0]))  # Rigify settles on the second evaluation after a jump
    for f in frames:
        bpy.context.scene.frame_set(int(f))
        out.append([tuple(obj.matrix_world @ obj.pose.bones[n].head) for n in names])
    return np.array(out)


def truncate(obj, last):
    """Delete every key after frame `last` from the object's action."""
    for fc in compat.action_fcurves(obj):
        for kp in reversed([kp for kp in fc.keyframe_points if kp.co[0] > last + 1e-6]):
            fc.keyframe_points.remove(kp)
        fc.update()


def continues_the_walk(obj, last, n=25, **settings):
    """Extend a truncated copy of the rig's walk by the default call (or with these settings):
    (summary, the error at 160, 320, 400, 560 ms over holding's, hip-relative deform-bone
    positions, and the largest change of any deform head on frames 1..last)."""
    frames = np.arange(last + 1, last + n + 1)
    truth = deform_heads(obj, frames)
    truncate(obj, last)
    before = deform_heads(obj, np.arange(1, last + 1))
    s = api.extend_motion(obj, n, **settings)
    change = np.abs(deform_heads(obj, np.arange(1, last + 1)) - before).max(axis=-1)
    worst = np.unravel_index(change.argmax(), change.shape)
    moved = (float(change.max()), f"frame {worst[0] + 1}", rig.retarget_for(obj, skeletons.H36M).rig.names[worst[1]])
    got, held = deform_heads(obj, frames), before[-1:]
    rel = [x - x[:, :1] for x in (truth, got, held)]
    fps = api.scene_fps(bpy.context.scene)
    at = [int(round(ms * fps / 1000)) - 1 for ms in (160, 320, 400, 560)]
    err = np.linalg.norm(rel[1] - rel[0], axis=-1).mean(axis=1)[at]
    hold = np.linalg.norm(rel[2] - rel[0], axis=-1).mean(axis=1)[at]
    return s, err / hold, moved


WALK_CUTS = (40, 50, 60, 66)  # the last observed frames of continues_the_walk_at: one window is noise


def continues_the_walk_at(obj, lasts=WALK_CUTS, n=34, **settings):
    """continues_the_walk from each of several last frames, each on a fresh copy of the rig's
    action; the last cut's extended copy is left playing: (every call's summary, the mean over the
    cuts of the error over holding's at 160, 320, 400, 560 ms, each cut's, and the largest change
    of an earlier frame over all cuts). The first call stores the bone mapping it found on the
    armature, so the later ones report it as the armature's own list."""
    original = obj.animation_data.action
    # the pose bones' own number properties (Rigify's IK/FK switches): a call that switches a limb
    # to FK sets them, and the next cut must start from the rig as it was
    props = {(pb.name, k): pb[k] for pb in obj.pose.bones for k in pb.keys() if isinstance(pb[k], (int, float))}
    ratios, moved, summaries = [], (0.0,), []
    for i, last in enumerate(lasts):
        if i:
            bpy.data.actions.remove(compat.play_instead(obj, original))
            for (bone, key), value in props.items():
                obj.pose.bones[bone][key] = value
        compat.play_instead(obj, original.copy())
        s, ratio, change = continues_the_walk(obj, last, n, **settings)
        summaries.append(s)
        ratios.append(ratio)
        moved = max(moved, change, key=lambda m: m[0])
    return summaries, np.mean(ratios, axis=0), np.array(ratios), moved


def key_leg_ik_from_fk(obj, frames):
    """Key the legs' IK controls (foot and the leg's swing control) where the FK legs are, frame by
    frame, then switch the legs to IK."""
    pairs = [(f"foot_ik.{s}", f"DEF-foot.{s}") for s in "LR"] + [(f"thigh_ik.{s}", f"DEF-thigh.{s}") for s in "LR"]
    for f in frames:
        bpy.context.scene.frame_set(int(f))
        want = {c: obj.pose.bones[d].matrix @ obj.data.bones[d].matrix_local.inverted() @
                obj.data.bones[c].matrix_local for c, d in pairs}
        for c, _ in pairs:  # feet and thighs do not hang from one another
            pb = obj.pose.bones[c]
            pb.matrix = want[c]
        bpy.context.view_layer.update()
        for c, _ in pairs:
            pb = obj.pose.bones[c]
            pb.keyframe_insert("location", frame=int(f))
            pb.keyframe_insert("rotation_quaternion" if pb.rotation_mode == "QUATERNION" else "rotation_euler",
                               frame=int(f))
    set_switches(obj, 0.0, ("left leg", "right leg"))


# ---------------------------------------------------------------- drawing, recorded

class DrawnRows:
    """What a panel's draw function puts on the screen, recorded in order: given in place of the
    UILayout (which exists only while Blender draws a window), with the real context. Each entry:
    (kind, operator id / property name / label text, whether it is enabled)."""

    def __init__(self, log=None, parent=None):
        self.log = [] if log is None else log
        self.parent, self.enabled, self.active = parent, True, True
        self.use_property_split = self.use_property_decorate = False
        self.scale_x = self.scale_y = 1.0

    def _enabled(self):
        return self.enabled and (self.parent is None or self.parent._enabled())

    def _child(self, *args, **kwargs):
        return DrawnRows(self.log, self)

    row = column = box = split = _child

    def operator(self, idname, **kwargs):
        self.log.append(("operator", idname, self._enabled()))

    def operator_menu_enum(self, idname, prop, **kwargs):
        self.log.append(("operator", idname, self._enabled()))

    def prop(self, data, name, **kwargs):
        self.log.append(("prop", name, self._enabled()))

    def prop_search(self, data, name, *args, **kwargs):
        self.log.append(("prop", name, self._enabled()))

    def label(self, text="", **kwargs):
        self.log.append(("label", text, self._enabled()))

    def separator(self, **kwargs):
        self.log.append(("separator", "", True))

    def template_list(self, *args, **kwargs):
        self.log.append(("list", args[0], self._enabled()))


DEFAULT_SIDEBAR_WIDTH = 220  # px at UI scale 1: a Sidebar's width as Blender opens it


def default_sidebar_width():
    """The Animation workspace's Dope Sheet Sidebar width in the factory startup file (5.0 keeps it
    open there, 220 px), else DEFAULT_SIDEBAR_WIDTH (3.4 keeps it closed)."""
    screen = bpy.data.workspaces["Animation"].screens[0] if "Animation" in bpy.data.workspaces else None
    widths = [r.width for a in (screen.areas if screen else ()) if a.type == "DOPESHEET_EDITOR"
              for r in a.regions if r.type == "UI" and r.width > 1]
    return max(widths) if widths else DEFAULT_SIDEBAR_WIDTH


def labels_cut(sidebar_width, scale=1.0):
    """The PVRED settings whose label is wider than its column in a Sidebar of that width: with
    property split a label gets 40% of the panel's width, less the panel's margins and padding
    (Blender's widget font, 11 points). [(setting, label px, column px)]."""
    import blf

    from pvred_blender import settings
    try:
        blf.size(0, 11 * scale)
    except TypeError:  # 3.4 still takes a dpi
        blf.size(0, 11, int(72 * scale))
    column = 0.4 * (sidebar_width - 2 * 12 * scale) - 8 * scale
    props = bpy.types.Scene.bl_rna.properties["pvred"].fixed_type.properties
    return [(name, round(blf.dimensions(0, props[name].name)[0]), round(column))
            for name in settings.SETTINGS if props[name].type != "BOOLEAN"
            and blf.dimensions(0, props[name].name)[0] > column]


def drawn(draw, context, **holder):
    """The rows a draw(self, context) function draws (holder: other attributes of its `self`)."""
    import types
    rows = DrawnRows()
    draw(types.SimpleNamespace(layout=rows, **holder), context)
    return rows.log


# ---------------------------------------------------------------- the runner

def checks_of(namespace):
    """A suite's checks: its check_* functions by name (tests/test_blender.py collects the same names)."""
    return {name: fn for name, fn in list(namespace.items()) if name.startswith("check_")}


def main(argv, checks):
    """Run the named checks (all by default), each from an empty scene; write OUT.json as
    {"version": ..., "results": {name: "ok" | "skip: why" | traceback}}."""
    out = argv[0]
    names = argv[1:] or list(checks)
    pvred_blender.register()
    results = {}
    for name in names:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        try:
            checks[name]()
            results[name] = "ok"
        except Skip as s:
            results[name] = f"skip: {s}"
        except Exception:
            results[name] = traceback.format_exc()
    with open(out + ".tmp", "w") as f:
        json.dump({"version": bpy.app.version_string, "results": results}, f, indent=1)
    os.replace(out + ".tmp", out)


def run_as_script(checks):
    """A suite's entry point: blender -b --python SUITE -- OUT.json [names], or python SUITE OUT.json [names]."""
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    main(args, checks)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)  # the bpy module can hang in its exit handlers
