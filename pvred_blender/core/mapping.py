"""Bone mappings (model joint -> bone name): naming presets, automatic mapping, checks (no bpy).

Presets:
- dataset: bone names equal the model's joint names (armatures made by the extension, and the
  armature of the BVH files a model was trained on).
- cmu_bvh: the CMU database's BVH conversions (Hips, LHipJoint, LeftUpLeg, ..., LThumb).
- mixamo: Mixamo rigs (`mixamorig:Hips`, ...); any `prefix:` before the names is accepted.
- auto: body parts found from bone names and the bone tree (automap.py): Rigify, CC_Base,
  Unreal's mannequin, 3ds Max Biped, VRM, plain names (`UpperLeg_L`) and the above.
A preset that maps every body part wins (the dataset names map the fingers and end sites
too); else automatic mapping. Either way the torso, head, both arms and both legs must be mapped
(`missing_parts`), unless a partial mapping is asked for.
A joint matches its bone where the bone's head sits at the joint (both rotate what lies below).
"""
from . import automap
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


def preset_mapping(skeleton, preset, bone_names, parents=None):
    """{joint name: bone name} of one preset, for the bones the armature has (parents: the bones'
    parent indices, which automatic mapping needs)."""
    bones = set(bone_names)
    if preset == "auto":
        return automap.automatic_mapping(skeleton, list(bone_names), list(parents))[0]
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
    return ("auto", "dataset") + tuple(PRESETS.get(skeleton.name, {}))


def missing_parts(skeleton, mapping):
    """The body parts a mapping leaves without a bone, in words with their joint names: the hips,
    head, thorax (the top spine joint), and each arm's and leg's main joints (clavicles, toes and
    CMU's hip joints are optional)."""
    model = automap.model_parts(skeleton)
    out = []
    for what, joint in (("the hips", model.hips), ("the head", model.head),
                        ("the chest", model.spine[-1] if model.spine else None)):
        if joint is not None and not mapping.get(joint):
            out.append(f"{what} ({joint})")
    for side, word in (("L", "left"), ("R", "right")):
        for limb, parts in automap.LIMB_PARTS.items():
            gone = [model.sides[side][p] for p in parts if p not in automap.OPTIONAL_PARTS
                    and p in model.sides[side] and not mapping.get(model.sides[side][p])]
            if gone:
                out.append(f"the {word} {limb} ({', '.join(gone)})")
    return out


def detect(skeleton, bone_names, parents):
    """(preset name, {joint: bone}): the naming preset that maps every body part with the most
    bones, else automatic mapping ("auto"), which may be incomplete (see missing_parts)."""
    best = None
    for preset in available_presets(skeleton)[1:]:
        m = preset_mapping(skeleton, preset, bone_names)
        if not missing_parts(skeleton, m) and (best is None or len(m) > len(best[1])):
            best = (preset, m)
    return best or ("auto", preset_mapping(skeleton, "auto", bone_names, parents))


def check_complete(skeleton, mapping, armature_name, how, bone_names=()):
    """PVREDError (one line) when the mapping leaves a body part without a bone."""
    missing = missing_parts(skeleton, mapping)
    fix = "name them in the sidebar's bone list or pass mapping={joint: bone}"
    if missing and not any(mapping.values()):
        shown = ", ".join(list(bone_names)[:5]) + (", ..." if len(bone_names) > 5 else "")
        raise PVREDError(f"{how} recognises no body part among the bones of {armature_name!r} ({shown}): "
                         f"{fix} (joints of the {skeleton.name} model: {', '.join(skeleton.joint_names[:6])}, ...)")
    if missing:
        raise PVREDError(f"{how} finds no bones on {armature_name!r} for {'; '.join(missing)}: {fix}, or "
                         f"allow_partial=True to extend only the bones found")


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
