"""Bone-mapping presets (model joint -> bone name) and their detection from bone names (no bpy).

Presets:
- dataset: bone names equal the model's joint names (armatures made by the extension, and the
  armature of the BVH files a model was trained on).
- cmu_bvh: the CMU database's BVH conversions (Hips, LHipJoint, LeftUpLeg, ..., LThumb).
- mixamo: Mixamo rigs (`mixamorig:Hips`, ...); any `prefix:` before the names is accepted.
A joint matches its bone where the bone's head sits at the joint (both rotate what lies below).
"""
from .errors import PVREDError
from .retarget import Retarget

_SIDES = (("l", "Left", "L"), ("r", "Right", "R"))


def _table(center, sided):
    """{joint: bone} from the centre joints and per-side templates: in joint names {s} is l/r and
    {side} Left/Right; in bone names {side} is Left/Right and {short} L/R."""
    m = dict(center)
    for s, side, short in _SIDES:
        m.update({j.format(s=s, side=side): b.format(side=side, short=short) for j, b in sided.items()})
    return m


_ARM_LEG = {"{s}femur": "{side}UpLeg", "{s}tibia": "{side}Leg", "{s}foot": "{side}Foot", "{s}toes": "{side}ToeBase",
            "{s}clavicle": "{side}Shoulder", "{s}humerus": "{side}Arm", "{s}radius": "{side}ForeArm",
            "{s}wrist": "{side}Hand"}
_H36M_BODY = {"{side}" + part: "{side}" + part
              for part in ("UpLeg", "Leg", "Foot", "ToeBase", "Shoulder", "Arm", "ForeArm", "Hand")}

PRESETS = {
    "cmu": {
        "cmu_bvh": _table({"root": "Hips", "lowerback": "LowerBack", "upperback": "Spine", "thorax": "Spine1",
                           "lowerneck": "Neck", "upperneck": "Neck1", "head": "Head"},
                          {**_ARM_LEG, "{s}hipjoint": "{short}HipJoint", "{s}hand": "{side}FingerBase",
                           "{s}fingers": "{side}HandIndex1", "{s}thumb": "{short}Thumb"}),
        "mixamo": _table({"root": "Hips", "lowerback": "Spine", "upperback": "Spine1", "thorax": "Spine2",
                          "lowerneck": "Neck", "head": "Head", "head_end": "HeadTop_End"},
                         {**_ARM_LEG, "{s}toes_end": "{side}Toe_End"}),
    },
    # Human3.6M's own names are BVH-style; the rigs differ in the spine and the end bones
    "h36m": {
        "cmu_bvh": _table({"Hips": "Hips", "Spine": "LowerBack", "Spine1": "Spine1", "Neck": "Neck", "Head": "Head"},
                          _H36M_BODY),
        "mixamo": _table({"Hips": "Hips", "Spine": "Spine", "Spine1": "Spine2", "Neck": "Neck", "Head": "Head",
                          "Head_End": "HeadTop_End"}, {**_H36M_BODY, "{side}ToeBase_End": "{side}Toe_End"}),
    },
}


def _unprefixed(bone_names):
    """{name without a `prefix:` part: bone name} (Mixamo's `mixamorig:`, `mixamorig1:`, ...)."""
    out = {}
    for n in bone_names:
        out.setdefault(n.rsplit(":", 1)[-1], n)
    return out


def preset_mapping(skeleton, preset, bone_names):
    """{joint name: bone name} of one preset, for the bones the armature has."""
    bones = set(bone_names)
    if preset == "dataset":
        return {j: j for j in skeleton.joint_names if j in bones}
    table = PRESETS.get(skeleton.name, {}).get(preset)
    if table is None:
        raise PVREDError(f"no {preset!r} bone-mapping preset for the {skeleton.name} model "
                         f"(presets: {', '.join(available_presets(skeleton))})")
    plain = _unprefixed(bone_names)
    out = {}
    for joint, bone in table.items():
        if joint in skeleton.joint_names:
            hit = bone if bone in bones else plain.get(bone)
            if hit is not None:
                out[joint] = hit
    return out


def available_presets(skeleton):
    return ("dataset",) + tuple(PRESETS.get(skeleton.name, {}))


def detect(skeleton, bone_names):
    """(preset name, {joint: bone}) of the preset matching most bones (the root must match)."""
    best = None
    root = skeleton.joint_names[0]
    for preset in available_presets(skeleton):
        m = preset_mapping(skeleton, preset, bone_names)
        if root in m and (best is None or len(m) > len(best[1])):
            best = (preset, m)
    if best is None:
        shown = ", ".join(list(bone_names)[:5]) + (", ..." if len(bone_names) > 5 else "")
        raise PVREDError(f"no bone-mapping preset ({', '.join(available_presets(skeleton))}) finds the root "
                         f"{root!r} of the {skeleton.name} model among the bones ({shown}): map the bones by hand")
    return best


def build(skeleton, rig, mapping, source=""):
    """A Retarget from {joint name: bone name} (empty bone = unmapped); names checked first.
    source: where the mapping came from, for the report."""
    joint_bones = [None] * skeleton.n_joints
    for joint, bone in mapping.items():
        if joint not in skeleton.joint_names:
            raise PVREDError(f"the mapping names joint {joint!r}, which the {skeleton.name} model does not have")
        if not bone:
            continue
        b = rig.index(bone)
        if b is None:
            raise PVREDError(f"the mapping gives joint {joint!r} the bone {bone!r}, which the armature does not have")
        joint_bones[skeleton.joint_names.index(joint)] = b
    return Retarget(skeleton, rig, joint_bones, source)
