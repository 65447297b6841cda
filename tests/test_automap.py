"""Automatic bone mapping on the naming conventions of the rigs animators have (no Blender)."""
import pytest

from pvred_blender.core import automap, skeletons
from tests.rig_conventions import CONVENTIONS, build


def _tree(spec):
    names = [s[0] for s in spec]
    return names, [names.index(s[1]) if s[1] else -1 for s in spec]


@pytest.mark.parametrize("convention", CONVENTIONS)
def test_body_parts_are_found_on_each_convention(convention):
    spec, expected = build(convention)
    names, parents = _tree(spec)
    body = automap.find_body_parts(names, parents)
    got = {"hips": names[body.hips], "head": names[body.head], "spine": [names[b] for b in body.spine],
           "neck": [names[b] for b in body.neck]}
    for side in "LR":
        got.update({f"{p}_{side}": names[b] for p, b in body.sides[side].items()})
    assert got == expected
    assert not body.missing()


@pytest.mark.parametrize("convention", CONVENTIONS)
@pytest.mark.parametrize("skeleton", [skeletons.CMU, skeletons.H36M], ids=lambda s: s.name)
def test_every_body_joint_of_both_models_is_mapped(convention, skeleton):
    spec, expected = build(convention)
    names, parents = _tree(spec)
    mapping, _ = automap.automatic_mapping(skeleton, names, parents)
    model = automap.model_parts(skeleton)
    needed = [model.hips, model.head, model.spine[0], model.spine[-1]]
    needed += [j for s in "LR" for p, j in model.sides[s].items() if p not in automap.OPTIONAL_PARTS]
    assert set(needed) <= set(mapping), sorted(set(needed) - set(mapping))
    assert mapping[model.spine[-1]] == expected["spine"][-1]  # the arms hang from the thorax's bone
    assert mapping[model.neck[0]] == expected["neck"][0]
    assert len(set(mapping.values())) == len(mapping)


@pytest.mark.parametrize("name,part,side", [
    ("mixamorig:LeftUpLeg", "thigh", "L"), ("CC_Base_R_Calf", "calf", "R"), ("thigh_fk.L", "thigh", "L"),
    ("Bip01 L Forearm", "forearm", "L"), ("J_Bip_R_UpperArm", "upperarm", "R"), ("lfemur", "thigh", "L"),
    ("rhumerus", "upperarm", "R"), ("LeftShoulder", "clavicle", "L"), ("ball_r", "toe", "R"),
    ("UpperLeg_L", "thigh", "L"), ("lowerarm_l", "forearm", "L"), ("DEF-shin.R.001", "calf", "R"),
    ("lowerback", "spine", None), ("pelvis", "hips", None), ("LHipJoint", "hipjoint", "L"),
    ("CC_Base_L_ThighTwist01", "thigh", "L")])
def test_names_are_read_as_body_parts(name, part, side):
    kind = automap.classify(name)
    assert (kind.part, kind.side) == (part, side)


@pytest.mark.parametrize("name", ["mixamorig:LeftHandIndex1", "CC_Base_L_Mid1", "CC_Base_L_KneeShareBone",
                                  "thigh_ik.L", "ORG-thigh.L", "MCH-shin_ik.L", "HeadTop_End", "LeftToe_End",
                                  "Bip01 L Toe0Nub", "upper_arm_tweak.L", "ik_foot_l", "CC_Base_L_Eye",
                                  "thigh_parent.L", "root", "Thigh", "forehead.L"])
def test_bones_outside_the_main_chain_are_skipped(name):
    assert automap.classify(name).part is None


def test_missing_limbs_are_named():
    spec, _ = build("plain")
    spec = [s for s in spec if not s[0].endswith(("Arm_R", "Hand_R", "LowerLeg_L", "Foot_L", "Toes_L"))]
    names, parents = _tree(spec)
    missing = automap.find_body_parts(names, parents).missing()
    assert missing == ["the left leg (calf, foot)", "the right arm (upperarm, forearm, hand)"]


@pytest.mark.parametrize("n_bones,expect", [(1, [("c", 0)]), (2, [("a", 0), ("c", 1)]),
                                            (3, [("a", 0), ("b", 1), ("c", 2)]),
                                            (5, [("a", 0), ("b", 2), ("c", 4)])])
def test_spread_pins_the_top_and_bottom(n_bones, expect):
    assert automap.spread(["a", "b", "c"], list(range(n_bones))) == expect
