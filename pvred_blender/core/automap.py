"""Automatic bone mapping: a humanoid's body parts found from bone names and the bone tree (no bpy).

A bone name is split into lower-case tokens (separators, camelCase, digits: `mixamorig:LeftUpLeg`
-> mixamorig, left, up, leg; `CC_Base_L_Thigh` -> cc, base, l, thigh; `thigh_fk.L` -> thigh, fk,
l). Side tokens: l/left, r/right, also glued in front of a part (`lfemur`, CMU's ASF names).
The rest, joined, names the part (`upleg`, `upperleg`, `thigh`, `femur` are all a thigh).
Bones that are not the body's main chain are skipped: twist, share, roll and helper bones,
fingers and toes' joints, face, IK/pole/tweak controls, Rigify's ORG-/MCH- bones, end sites.

The tree then decides (names alone are ambiguous: Mixamo's `LeftShoulder` is a clavicle, a
thigh has a calf below it): each limb is the first chain of candidates that are ancestors of one
another (thigh > calf > foot > toe, clavicle > upper arm > forearm > hand); the thorax is the
lowest common ancestor of both upper arms and the head; the hips are the lowest common ancestor
of both thighs and the thorax (or the pelvis just above it, as in 3ds Max Biped); the spine is
the path from the hips up to the thorax, the neck the path from the thorax to the head.
"""
import re
from dataclasses import dataclass, field

from . import skeletons

LIMB_PARTS = {"leg": ("hipjoint", "thigh", "calf", "foot", "toe"), "arm": ("clavicle", "upperarm", "forearm", "hand")}
OPTIONAL_PARTS = ("clavicle", "toe", "hipjoint")  # a rig may lack these; every other part is needed

# (part, words): the first entry whose word is in the joined name wins, so longer words come first
_PART_WORDS = (
    ("hipjoint", ("hipjoint",)),
    ("forearm", ("forearm", "lowerarm", "elbow", "radius", "ulna", "lowarm")),
    ("upperarm", ("upperarm", "uparm", "humerus", "arm")),
    ("clavicle", ("clavicle", "collar", "shoulder", "clav")),
    ("hand", ("hand", "wrist")),
    ("thigh", ("upperleg", "upleg", "thigh", "femur")),
    ("calf", ("lowerleg", "lowleg", "calf", "shin", "knee", "tibia", "leg")),
    ("foot", ("foot", "ankle")),
    ("toe", ("toebase", "toes", "toe", "ball")),
    ("hips", ("hips", "pelvis", "hip")),
    ("spine", ("spine", "chest", "waist", "back", "abdomen", "torso", "thorax")),
    ("neck", ("neck",)),
    ("head", ("head",)),
)
_SIDED_PARTS = {"hipjoint", "forearm", "upperarm", "clavicle", "hand", "thigh", "calf", "foot", "toe"}
_SIDE_WORDS = {"l": "L", "left": "L", "r": "R", "right": "R"}
# whole tokens that mark a bone outside the main chain
_SKIP_TOKENS = {"twist", "share", "sharebone", "roll", "helper", "ik", "pole", "target", "tweak", "parent", "socket",
                "end", "nub", "tip", "top", "jiggle", "corrective", "bend", "org", "mch", "wgt", "vis", "prop",
                "weapon", "thumb", "index", "middle", "mid", "ring", "pinky", "little", "finger", "fingers", "carpal",
                "metacarpal", "eye", "eyes", "jaw", "tongue", "teeth", "tooth", "lip", "lips", "brow", "lid", "ear",
                "cheek", "nose", "chin", "breast", "hair", "bigtoe", "pinkytoe", "ringtoe", "midtoe", "indextoe",
                "facial", "upperjaw", "ribs", "master", "ctrl", "control", "offset", "adjust", "scale", "attach",
                "handle", "grip", "poke", "palm", "heel", "spin", "swing", "rot"}
_TWISTY = {"twist", "roll"}  # kept as a last resort: CC_Base's neck bones are NeckTwist01/02


def tokens(name):
    """Lower-case tokens of a bone name: separators, camelCase and digits split it."""
    out = []
    for chunk in re.split(r"[^A-Za-z0-9]+", name):
        out.extend(t.lower() for t in re.findall(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+", chunk))
    return out


@dataclass(frozen=True)
class BoneKind:
    part: str = None      # one of _PART_WORDS' parts, or None
    side: str = None      # "L", "R" or None
    twisty: bool = False  # a twist or roll bone: used only where no plain bone serves


def classify(name):
    """What a bone is, from its name alone."""
    words = tokens(name.rsplit(":", 1)[-1])
    side = None
    rest = []
    for w in words:
        if w in _SIDE_WORDS and side is None:
            side = _SIDE_WORDS[w]
            continue
        if w[:1] in "lr" and side is None and w[1:] in _GLUED_PARTS:  # CMU's lfemur, rhand
            side = _SIDE_WORDS[w[0]]
            w = w[1:]
        if not w.isdigit():
            rest.append(w)
    rest = [w for w in rest if w not in ("cc", "base", "bip", "def", "mixamorig", "j", "b", "jbip", "bone")
            and not w.startswith(("bip0", "mixamorig"))]
    joined = "".join(rest)
    part = next((p for p, ws in _PART_WORDS if any(w in joined for w in ws)), None)
    if part is None:
        return BoneKind()
    skip = {w for w in rest if w in _SKIP_TOKENS}
    twisty = bool(skip & _TWISTY) or any(t in joined for t in _TWISTY)
    if skip - _TWISTY or any(t in joined for t in ("sharebone", "share")):
        return BoneKind()
    if part in _SIDED_PARTS and side is None:
        return BoneKind()
    if part not in _SIDED_PARTS and side is not None:
        return BoneKind() if part != "hips" else BoneKind("hipjoint", side, twisty)
    return BoneKind(part, side, twisty)


_GLUED_PARTS = {"femur", "tibia", "foot", "toes", "clavicle", "humerus", "radius", "wrist", "hand", "hipjoint",
                "thigh", "calf", "shin", "forearm", "upperarm", "uparm", "upleg", "shldr", "collar"}


@dataclass
class BodyParts:
    """The bones found for each part: hips, spine (bottom to top), neck (bottom to top), head,
    and per side {part: bone} for legs and arms. Bone indices into the rig's lists."""
    hips: int = None
    spine: list = field(default_factory=list)
    neck: list = field(default_factory=list)
    head: int = None
    sides: dict = field(default_factory=lambda: {"L": {}, "R": {}})

    def missing(self):
        """Parts that must be there and are not, in words ("the left leg's calf", ...)."""
        out = []
        for name in ("hips", "head"):
            if getattr(self, name) is None:
                out.append(f"the {name}")
        if self.hips is not None and self.head is not None and not self.spine:
            out.append("a spine bone between the hips and the arms")
        for side, word in (("L", "left"), ("R", "right")):
            for limb, parts in LIMB_PARTS.items():
                gone = [p for p in parts if p not in OPTIONAL_PARTS and p not in self.sides[side]]
                if gone:
                    out.append(f"the {word} {limb} ({', '.join(gone)})")
        return out


class _Tree:
    def __init__(self, parents):
        self.parents = list(parents)

    def ancestors(self, b):
        return skeletons.ancestors(self.parents, b)

    def is_below(self, b, a):
        return a in self.ancestors(b)

    def depth(self, b):
        return len(self.ancestors(b))

    def common_ancestor(self, bones):
        """The lowest bone that is (or is above) every one of `bones`."""
        paths = [[b] + self.ancestors(b) for b in bones]
        shared = set(paths[0]).intersection(*paths[1:])
        return next((b for b in paths[0] if b in shared), None)

    def path(self, top, bottom):
        """Bones strictly between `top` and `bottom` (bottom below top), top to bottom."""
        out = []
        for b in self.ancestors(bottom):
            if b == top:
                return out[::-1]
            out.append(b)
        return None


def _limb_chain(tree, kinds, side, parts):
    """{part: bone} of the first chain of this side's candidates lying one below another, optional
    parts (clavicle, toe) tried with and then without; where no chain is complete, the longest."""
    cands = {p: sorted((b for b, k in enumerate(kinds) if k.part == p and k.side == side),
                       key=lambda b: (kinds[b].twisty, tree.depth(b), b)) for p in parts}

    longest = []

    def extend(chain, rest):
        nonlocal longest
        if len(chain) > len(longest):
            longest = chain
        if not rest:
            return chain
        part = rest[0]
        above = chain[-1][1] if chain else None
        options = [b for b in cands[part] if above is None or tree.is_below(b, above)]
        # the topmost candidate of a part (a thigh's second segment, thigh.001, is also a "thigh")
        options = [b for b in options if not any(tree.is_below(b, o) for o in options if o != b)]
        for b in options:
            got = extend(chain + [(part, b)], rest[1:])
            if got is not None:
                return got
        if part in OPTIONAL_PARTS:
            return extend(chain, rest[1:])
        return None

    found = extend([], list(parts))
    return dict(found if found is not None else longest)  # an incomplete limb: as far as it goes


def find_body_parts(names, parents):
    """BodyParts of a rig from its bone names and parent indices (-1 for a top bone)."""
    tree = _Tree(parents)
    kinds = [classify(n) for n in names]
    body = BodyParts()
    for side in ("L", "R"):
        for parts in LIMB_PARTS.values():
            body.sides[side].update(_limb_chain(tree, kinds, side, parts))
    arms = [body.sides[s].get("clavicle", body.sides[s].get("upperarm")) for s in "LR"]
    legs = [body.sides[s].get("thigh") for s in "LR"]
    heads = sorted((b for b, k in enumerate(kinds) if k.part == "head"), key=tree.depth)
    heads = [h for h in heads if all(a is None or not tree.is_below(a, h) for a in arms)]
    body.head = heads[0] if heads else None
    if body.head is None:
        return body
    arms = [a for a in arms if a is not None]
    if arms:
        thorax = tree.common_ancestor(arms + [body.head])
    else:  # no arm (named as missing): the spine bone nearest below the head
        thorax = next((b for b in tree.ancestors(body.head) if kinds[b].part == "spine"), None)
    # Biped hangs the clavicles from the neck: the thorax is the spine bone below it
    while thorax is not None and kinds[thorax].part == "neck":
        thorax = tree.parents[thorax] if tree.parents[thorax] >= 0 else None
    if thorax is None or thorax in arms or thorax == body.head:
        return body
    if None not in legs:
        hips = tree.common_ancestor(legs + [thorax])
        if hips is not None and hips != thorax:
            # Biped: the thighs hang from the first spine bone; the pelvis is above it
            while tree.parents[hips] >= 0 and kinds[tree.parents[hips]].part == "hips":
                hips = tree.parents[hips]
            body.hips = hips
    else:  # a leg is missing (and named so): the hips by name, to say only what is missing
        body.hips = next((b for b in tree.ancestors(thorax) if kinds[b].part == "hips"), None)
    if body.hips is None:
        return body
    spine = tree.path(body.hips, thorax) + [thorax]
    body.spine = _plain(spine, kinds)
    body.neck = _plain(tree.path(thorax, body.head) or [], kinds)
    return body


def _plain(bones, kinds):
    """The bones that are not twist or roll bones, unless all of them are (CC_Base's neck)."""
    plain = [b for b in bones if not kinds[b].twisty]
    return plain or list(bones)


def spread(model_joints, bones, one_bone_takes=-1):
    """Pairs (model joint, bone) spreading a chain of model joints over a chain of bones, both
    bottom to top: the last joint gets the last bone, the first the first, the middle ones
    evenly; joints left over where the rig has fewer bones stay unmapped (from the middle). A
    single bone goes to joint `one_bone_takes`: the spine's top (the thorax, where the arms
    attach), the neck's bottom."""
    m, n = len(model_joints), len(bones)
    if not m or not n:
        return []
    if n == 1:
        return [(model_joints[one_bone_takes], bones[0])]
    if m == 1:
        return [(model_joints[0], bones[0])]
    if n >= m:
        picks = [round(i * (n - 1) / (m - 1)) for i in range(m)]
        return list(zip(model_joints, (bones[i] for i in picks)))
    # fewer bones than joints: the first and last joints, then middle joints evenly
    chosen = [round(i * (m - 1) / (n - 1)) for i in range(n)]
    return [(model_joints[c], bones[i]) for i, c in enumerate(chosen)]


# The model skeletons' joints for each part: spine and neck bottom to top; per side {part: joint}
# with {s} = l/r (CMU) or {side} = Left/Right (Human3.6M)
MODEL_PARTS = {
    "cmu": {"hips": "root", "spine": ("lowerback", "upperback", "thorax"), "neck": ("lowerneck", "upperneck"),
            "head": "head",
            "sided": {"hipjoint": "{s}hipjoint", "thigh": "{s}femur", "calf": "{s}tibia", "foot": "{s}foot",
                      "toe": "{s}toes", "clavicle": "{s}clavicle", "upperarm": "{s}humerus", "forearm": "{s}radius",
                      "hand": "{s}wrist"}},
    "h36m": {"hips": "Hips", "spine": ("Spine", "Spine1"), "neck": ("Neck",), "head": "Head",
             "sided": {"thigh": "{side}UpLeg", "calf": "{side}Leg", "foot": "{side}Foot", "toe": "{side}ToeBase",
                       "clavicle": "{side}Shoulder", "upperarm": "{side}Arm", "forearm": "{side}ForeArm",
                       "hand": "{side}Hand"}},
}
_SIDE_FORMAT = {"L": {"s": "l", "side": "Left"}, "R": {"s": "r", "side": "Right"}}


def model_parts(skeleton):
    """BodyParts of a model skeleton as joint names: the dataset tables, else (a model trained on
    other BVH files) found from its joint names like any rig's."""
    table = MODEL_PARTS.get(skeleton.name)
    if table is None:
        body = find_body_parts(skeleton.joint_names, skeleton.parents)
        name = skeleton.joint_names.__getitem__
        return BodyParts(None if body.hips is None else name(body.hips), [name(b) for b in body.spine],
                         [name(b) for b in body.neck], None if body.head is None else name(body.head),
                         {s: {p: name(b) for p, b in parts.items()} for s, parts in body.sides.items()})
    sides = {s: {p: j.format(**_SIDE_FORMAT[s]) for p, j in table["sided"].items()} for s in "LR"}
    return BodyParts(table["hips"], list(table["spine"]), list(table["neck"]), table["head"], sides)


def automatic_mapping(skeleton, names, parents):
    """({model joint: bone name}, BodyParts of the rig) found from the rig's names and tree."""
    body = find_body_parts(names, parents)
    return mapping_from_parts(skeleton, names, body), body


def mapping_from_parts(skeleton, names, body):
    """{model joint: bone name} from a rig's BodyParts (bone indices into names)."""
    model = model_parts(skeleton)
    pairs = []
    if body.hips is not None and model.hips is not None:
        pairs.append((model.hips, body.hips))
    pairs += spread(model.spine, body.spine)
    # the neck chain and the head: the head joint takes the head bone, the neck joints the rest
    pairs += spread(model.neck, body.neck, one_bone_takes=0)
    if body.head is not None and model.head is not None:
        pairs.append((model.head, body.head))
    for side in "LR":
        for part, joint in model.sides[side].items():
            if part in body.sides[side]:
                pairs.append((joint, body.sides[side][part]))
    joints = set(skeleton.joint_names)
    return {j: names[b] for j, b in pairs if j in joints}
