"""Armatures named and built as the rigs animators have (numpy only; the Blender suite builds them).

One humanoid (metres, Z up, facing -Y, its left at +X) named after each convention, with what
those rigs carry besides the body: an extra root above the hips, twist and share bones, fingers,
end bones, IK helpers, face bones. `build(convention)` -> (spec, expected) where spec is
[(name, parent name or None, head, tail, roll)] parents first, and expected is {part: bone name}
for the parts automatic mapping must find ("spine"/"neck": lists bottom to top).
"""
import numpy as np

HEADS = {"hips": (0, 0, 1.0), "spine": [(0, 0, 1.1), (0, 0, 1.25), (0, 0, 1.4), (0, 0, 1.45), (0, 0, 1.5)],
         "neck": [(0, 0, 1.55), (0, 0, 1.6)], "head": (0, 0, 1.66), "head_end": (0, 0, 1.85),
         "clavicle": (0.03, 0, 1.48), "upperarm": (0.18, 0, 1.48), "forearm": (0.45, 0, 1.48),
         "hand": (0.7, 0, 1.48), "finger": (0.78, 0, 1.48), "finger_end": (0.84, 0, 1.48),
         "hipjoint": (0.0, 0, 1.0), "thigh": (0.1, 0, 0.95), "calf": (0.1, 0.01, 0.5), "foot": (0.1, 0, 0.08),
         "toe": (0.1, -0.12, 0.02), "toe_end": (0.1, -0.2, 0.02)}


def _sided(name, side):
    """A per-side name template filled in: {L} L/R, {Left} Left/Right, {l} l/r."""
    return name.format(L=side, Left={"L": "Left", "R": "Right"}[side], l=side.lower())


# per convention: names for the body's parts and the extras; spine/neck are lists (their count
# is the convention's); "sided" names use {L}/{Left}/{l}; "thigh_parent"/"clavicle_parent" say
# which bone the thighs and clavicles hang from when it is not the hips / the top spine bone
CONVENTIONS = {
    "mixamo": {"root": None, "hips": "mixamorig:Hips", "spine": ["mixamorig:Spine", "mixamorig:Spine1",
                                                                 "mixamorig:Spine2"],
               "neck": ["mixamorig:Neck"], "head": "mixamorig:Head", "head_end": "mixamorig:HeadTop_End",
               "clavicle": "mixamorig:{Left}Shoulder", "upperarm": "mixamorig:{Left}Arm",
               "forearm": "mixamorig:{Left}ForeArm", "hand": "mixamorig:{Left}Hand",
               "finger": "mixamorig:{Left}HandIndex1", "thigh": "mixamorig:{Left}UpLeg", "calf": "mixamorig:{Left}Leg",
               "foot": "mixamorig:{Left}Foot", "toe": "mixamorig:{Left}ToeBase", "toe_end": "mixamorig:{Left}Toe_End"},
    "cmu_bvh": {"root": None, "hips": "Hips", "spine": ["LowerBack", "Spine", "Spine1"], "neck": ["Neck", "Neck1"],
                "head": "Head", "head_end": None, "hipjoint": "{L}HipJoint", "clavicle": "{Left}Shoulder",
                "upperarm": "{Left}Arm", "forearm": "{Left}ForeArm", "hand": "{Left}Hand",
                "finger": "{Left}FingerBase", "thigh": "{Left}UpLeg", "calf": "{Left}Leg", "foot": "{Left}Foot",
                "toe": "{Left}ToeBase", "toe_end": None},
    "cc_base": {"root": "RL_BoneRoot", "hips": "CC_Base_Hip", "pelvis": "CC_Base_Pelvis",
                "spine": ["CC_Base_Waist", "CC_Base_Spine01", "CC_Base_Spine02"],
                "neck": ["CC_Base_NeckTwist01", "CC_Base_NeckTwist02"], "head": "CC_Base_Head",
                "head_end": "CC_Base_FacialBone", "clavicle": "CC_Base_{L}_Clavicle",
                "upperarm": "CC_Base_{L}_Upperarm",
                "forearm": "CC_Base_{L}_Forearm", "hand": "CC_Base_{L}_Hand", "finger": "CC_Base_{L}_Mid1",
                "thigh": "CC_Base_{L}_Thigh", "calf": "CC_Base_{L}_Calf", "foot": "CC_Base_{L}_Foot",
                "toe": "CC_Base_{L}_ToeBase", "toe_end": "CC_Base_{L}_BigToe1",
                "twists": {"thigh": ["CC_Base_{L}_ThighTwist01", "CC_Base_{L}_ThighTwist02"],
                           "calf": ["CC_Base_{L}_CalfTwist01", "CC_Base_{L}_KneeShareBone"],
                           "upperarm": ["CC_Base_{L}_UpperarmTwist01"],
                           "forearm": ["CC_Base_{L}_ForearmTwist01", "CC_Base_{L}_ElbowShareBone"],
                           "foot": ["CC_Base_{L}_ToeBaseShareBone"]}},
    "unreal": {"root": "root", "hips": "pelvis", "spine": ["spine_01", "spine_02", "spine_03", "spine_04", "spine_05"],
               "neck": ["neck_01", "neck_02"], "head": "head", "head_end": None, "clavicle": "clavicle_{l}",
               "upperarm": "upperarm_{l}", "forearm": "lowerarm_{l}", "hand": "hand_{l}", "finger": "index_01_{l}",
               "thigh": "thigh_{l}", "calf": "calf_{l}", "foot": "foot_{l}", "toe": "ball_{l}", "toe_end": None,
               "twists": {"thigh": ["thigh_twist_01_{l}"], "calf": ["calf_twist_01_{l}"],
                          "upperarm": ["upperarm_twist_01_{l}"], "forearm": ["lowerarm_twist_01_{l}"]},
               "root_extras": ["ik_foot_root", "ik_hand_root"]},
    "biped": {"root": "Bip01", "hips": "Bip01 Pelvis", "spine": ["Bip01 Spine", "Bip01 Spine1", "Bip01 Spine2"],
              "neck": ["Bip01 Neck"], "head": "Bip01 Head", "head_end": "Bip01 HeadNub",
              "clavicle": "Bip01 {L} Clavicle", "upperarm": "Bip01 {L} UpperArm", "forearm": "Bip01 {L} Forearm",
              "hand": "Bip01 {L} Hand", "finger": "Bip01 {L} Finger0", "thigh": "Bip01 {L} Thigh",
              "calf": "Bip01 {L} Calf", "foot": "Bip01 {L} Foot", "toe": "Bip01 {L} Toe0",
              "toe_end": "Bip01 {L} Toe0Nub",
              "thigh_parent": "spine0", "clavicle_parent": "neck0"},
    "vrm": {"root": "Root", "hips": "J_Bip_C_Hips", "spine": ["J_Bip_C_Spine", "J_Bip_C_Chest", "J_Bip_C_UpperChest"],
            "neck": ["J_Bip_C_Neck"], "head": "J_Bip_C_Head", "head_end": "J_Sec_Hair1_01",
            "clavicle": "J_Bip_{L}_Shoulder", "upperarm": "J_Bip_{L}_UpperArm", "forearm": "J_Bip_{L}_LowerArm",
            "hand": "J_Bip_{L}_Hand", "finger": "J_Bip_{L}_Index1", "thigh": "J_Bip_{L}_UpperLeg",
            "calf": "J_Bip_{L}_LowerLeg", "foot": "J_Bip_{L}_Foot", "toe": "J_Bip_{L}_ToeBase", "toe_end": None},
    "plain": {"root": None, "hips": "Hips", "spine": ["Spine", "Chest"], "neck": ["Neck"], "head": "Head",
              "head_end": None, "clavicle": "Shoulder_{L}", "upperarm": "UpperArm_{L}", "forearm": "LowerArm_{L}",
              "hand": "Hand_{L}", "finger": None, "thigh": "UpperLeg_{L}", "calf": "LowerLeg_{L}", "foot": "Foot_{L}",
              "toe": "Toes_{L}", "toe_end": None},
    "blender": {"root": None, "hips": "hips", "spine": ["spine", "chest"], "neck": ["neck"], "head": "head",
                "head_end": None, "clavicle": "shoulder.{L}", "upperarm": "upper_arm.{L}", "forearm": "forearm.{L}",
                "hand": "hand.{L}", "finger": "f_index.01.{L}", "thigh": "thigh.{L}", "calf": "shin.{L}",
                "foot": "foot.{L}", "toe": "toe.{L}", "toe_end": None,
                "twists": {"upperarm": ["upper_arm.{L}.twist"]}},
}
LIMBS = (("thigh", "calf", "foot", "toe", "toe_end"), ("clavicle", "upperarm", "forearm", "hand", "finger",
                                                       "finger_end"))


def build(convention):
    c = CONVENTIONS[convention]
    spec, expected = [], {"spine": list(c["spine"]), "neck": list(c["neck"])}

    def add(name, parent, head, tail):
        spec.append((name, parent, np.asarray(head, float), np.asarray(tail, float), 0.0))

    top = c["root"]
    if top:
        add(top, None, (0, 0, 0), (0, 0.2, 0))
        for extra in c.get("root_extras", []):
            add(extra, top, (0, 0, 0), (0, 0.1, 0))
    spine_heads = HEADS["spine"][:len(c["spine"])]
    add(c["hips"], top, HEADS["hips"], spine_heads[0])
    expected["hips"] = c["hips"]
    below = c["hips"]
    if c.get("pelvis"):
        add(c["pelvis"], c["hips"], HEADS["hips"], (0, 0, 0.9))
    chain = c["spine"] + c["neck"] + [c["head"]]
    chain_heads = spine_heads + HEADS["neck"][:len(c["neck"])] + [HEADS["head"]]
    for i, (name, head) in enumerate(zip(chain, chain_heads)):
        tail = chain_heads[i + 1] if i + 1 < len(chain) else HEADS["head_end"]
        add(name, below, head, tail)
        below = name
    expected["head"] = c["head"]
    if c["head_end"]:
        add(c["head_end"], c["head"], HEADS["head_end"], np.add(HEADS["head_end"], (0, 0, 0.05)))
    named = {"spine0": c["spine"][0], "neck0": c["neck"][0], "hips": c["hips"]}
    for side, sign in (("L", 1), ("R", -1)):
        flip = np.array([sign, 1, 1])
        if c.get("hipjoint"):
            hj = _sided(c["hipjoint"], side)
            add(hj, c["hips"], HEADS["hipjoint"], HEADS["thigh"] * flip)
            expected["hipjoint_" + side] = hj
        for limb in LIMBS:
            parent = {"thigh": c.get("pelvis") or named.get(c.get("thigh_parent"), c["hips"]) if not c.get("hipjoint")
                      else _sided(c["hipjoint"], side),
                      "clavicle": named.get(c.get("clavicle_parent"), c["spine"][-1])}[limb[0]]
            for i, part in enumerate(limb):
                if not c.get(part):
                    continue
                name = _sided(c[part], side)
                head = np.asarray(HEADS[part], float) * flip
                nxt = next((p for p in limb[i + 1:] if p in HEADS), None)
                tail = np.asarray(HEADS[nxt], float) * flip if nxt else head + (0.05 * sign, -0.02, 0)
                add(name, parent, head, tail)
                for twist in c.get("twists", {}).get(part, []):
                    add(_sided(twist, side), name, head + 0.5 * (tail - head), tail)
                if part not in ("finger", "finger_end", "toe_end"):
                    expected[f"{part}_{side}"] = name
                parent = name
    return spec, expected
