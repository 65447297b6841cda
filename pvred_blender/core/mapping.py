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


def _cmu_bvh_for_cmu():
    m = {"root": "Hips", "lowerback": "LowerBack", "upperback": "Spine", "thorax": "Spine1",
         "lowerneck": "Neck", "upperneck": "Neck1", "head": "Head"}
    for s, side, short in _SIDES:
        m.update({f"{s}hipjoint": f"{short}HipJoint", f"{s}femur": f"{side}UpLeg", f"{s}tibia": f"{side}Leg",
                  f"{s}foot": f"{side}Foot", f"{s}toes": f"{side}ToeBase", f"{s}clavicle": f"{side}Shoulder",
                  f"{s}humerus": f"{side}Arm", f"{s}radius": f"{side}ForeArm", f"{s}wrist": f"{side}Hand",
                  f"{s}hand": f"{side}FingerBase", f"{s}fingers": f"{side}HandIndex1", f"{s}thumb": f"{short}Thumb"})
    return m


def _mixamo_for_cmu():
    m = {"root": "Hips", "lowerback": "Spine", "upperback": "Spine1", "thorax": "Spine2",
         "lowerneck": "Neck", "head": "Head", "head_end": "HeadTop_End"}
    for s, side, _ in _SIDES:
        m.update({f"{s}femur": f"{side}UpLeg", f"{s}tibia": f"{side}Leg", f"{s}foot": f"{side}Foot",
                  f"{s}toes": f"{side}ToeBase", f"{s}toes_end": f"{side}Toe_End", f"{s}clavicle": f"{side}Shoulder",
                  f"{s}humerus": f"{side}Arm", f"{s}radius": f"{side}ForeArm", f"{s}wrist": f"{side}Hand"})
    return m


def _body_for_h36m(spine, spine1, neck, toe_end, head_end):
    """Human3.6M's own names are BVH-style; the rigs differ in the spine and the end bones."""
    m = {"Hips": "Hips", "Spine": spine, "Spine1": spine1, "Neck": neck, "Head": "Head"}
    if head_end:
        m["Head_End"] = head_end
    for _, side, _ in _SIDES:
        for part in ("UpLeg", "Leg", "Foot", "ToeBase", "Shoulder", "Arm", "ForeArm", "Hand"):
            m[side + part] = side + part
        if toe_end:
            m[f"{side}ToeBase_End"] = side + toe_end
    return m


PRESETS = {
    "cmu": {"cmu_bvh": _cmu_bvh_for_cmu(), "mixamo": _mixamo_for_cmu()},
    "h36m": {"cmu_bvh": _body_for_h36m("LowerBack", "Spine1", "Neck", None, None),
             "mixamo": _body_for_h36m("Spine", "Spine2", "Neck", "Toe_End", "HeadTop_End")},
}
PRESET_NAMES = ("dataset", "cmu_bvh", "mixamo")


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


def build(skeleton, rig, mapping):
    """A Retarget from {joint name: bone name} (empty bone = unmapped); names checked first."""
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
    return Retarget(skeleton, rig, joint_bones)
