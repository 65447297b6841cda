"""The bundled model files, the model cache, and Model Auto's choice of a model for an armature."""
import os

import bpy

from . import rig
from .core import inbetween
from .core import mapping as mapping_core
from .core.engine import Engine
from .core.errors import PVREDError
from .core.modelfile import ModelFile, load_model

MODELS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "models")
BUNDLED = ("h36m", "cmu", "cmu_extra", "humanoid")
AUTO = "auto"  # the bundled model chosen from the armature (choose_model)
CMU_NAMINGS = ("dataset", "cmu_bvh")  # the CMU model's own names, the CMU database's BVH names
# joints only the CMU skeleton has (its BVH names LHipJoint, RHipJoint, LowerBack, Neck1): the rest of
# the cmu_bvh names (Hips, Spine, LeftUpLeg, ...) are common BVH and Mixamo names
CMU_ONLY_JOINTS = ("lhipjoint", "rhipjoint", "lowerback", "upperneck")
# The shortest observed window, in model frames (0.4 s at 25 fps), for model files that do not
# say (observed_min): the bundled models beat holding the pose from 12 observed frames on
# (BENCHMARKS.md, "Short clips").
MIN_OBSERVED = 10
_cache = {}  # (path, mtime) -> ModelFile, ("engine", id) -> Engine: clear_cache() empties it


def bundled_models():
    """Names of the models shipped in pvred_blender/models."""
    return [n for n in BUNDLED if os.path.isfile(os.path.join(MODELS_DIR, n + ".npz"))]


def get_model(model="h36m"):
    """A ModelFile from a bundled name, a path, or a ModelFile (loaded once and cached)."""
    if isinstance(model, ModelFile):
        return model
    if model == AUTO:
        raise PVREDError("Auto picks a bundled model when motion is extended: "
                         "pick Human3.6M, CMU, CMU + Extra or Humanoid here")
    if not str(model).strip():
        raise PVREDError("no model file given: Model is File, so pick a .npz file (or pick a bundled model)")
    path = os.path.join(MODELS_DIR, model + ".npz") if model in BUNDLED else bpy.path.abspath(str(model))
    if model in BUNDLED and not os.path.isfile(path):
        raise PVREDError(f"the bundled {model} model is not installed ({path})")
    if not os.path.exists(path) and os.sep not in str(model) and not str(model).endswith(".npz"):
        # a name, not a path: most likely a bundled one mistyped
        raise PVREDError(f"{model}: no such model (bundled: {AUTO}, {', '.join(BUNDLED)}; or a .npz file's path)")
    key = (path, os.path.getmtime(path) if os.path.isfile(path) else None)
    if key not in _cache:
        _cache[key] = load_model(path)
    return _cache[key]


def is_h36m_armature(obj):
    """True when the armature carries every Human3.6M joint name, the end joints too: the CMU
    database's BVH files share Human3.6M's body names (Hips, LeftUpLeg, Spine1, ...) but not its
    end joints (LeftWrist_End_End, ...)."""
    return set(get_model("h36m").skeleton.joint_names) <= {b.name for b in obj.data.bones}


def is_cmu_armature(obj):
    """True when a CMU naming (the CMU model's joint names, as its Add Model Armature makes them, or
    the CMU database's BVH names) maps the whole body and the joints only the CMU skeleton has
    (CMU_ONLY_JOINTS: LHipJoint, RHipJoint, LowerBack, Neck1), so a Mixamo or plain BVH rig is not one."""
    skel, names = get_model("cmu").skeleton, [b.name for b in obj.data.bones]
    for naming in CMU_NAMINGS:
        found = mapping_core.preset_mapping(skel, naming, names)
        if not mapping_core.missing_parts(skel, found) and all(j in found for j in CMU_ONLY_JOINTS):
            return True
    return False


# Model Auto's choice for every rig but the Human3.6M armature, best first: trained on CMU motion
# only, so free for commercial work. cmu_extra (the CMU model fine-tuned with train_extra's dance,
# swordplay, basketball and jumps) passed the rule of docs/benchmarks/licence_clean_default.md; cmu
# (the CMU training split alone) serves the paper's CMU tables. The humanoid model (Human3.6M
# motion too, research use only) is used only where it is asked for.
LICENCE_CLEAN = ("cmu_extra", "cmu")


def foreign_model():
    """The bundled model Auto gives a rig named like neither data set (and a CMU-named one): the
    first installed of LICENCE_CLEAN."""
    installed = bundled_models()
    return next((n for n in LICENCE_CLEAN if n in installed), LICENCE_CLEAN[-1])


# Model Auto's reasons (the report's words), and each in a few words for the status bar
GIVEN_MAPPING, H36M_NAMES = "a bone mapping was given", "the armature has its joint names"
CMU_NAMES, OTHER_NAMES = "the armature has the CMU data's bone names", "the armature is named like neither data set"
AUTO_SHORT = {GIVEN_MAPPING: "your mapping", H36M_NAMES: "Human3.6M names", CMU_NAMES: "CMU names",
              OTHER_NAMES: "any rig"}


def auto_choice(obj, mapping=None):
    """(bundled model name, why) that Model: Auto tries first on the armature: the Human3.6M model
    on an armature with every Human3.6M joint name (end joints too), and on every other rig the
    licence-clean CMU-skeleton model (foreign_model). With a mapping given the names are not
    looked at."""
    foreign = foreign_model()
    if mapping is not None:
        return foreign, GIVEN_MAPPING
    if is_h36m_armature(obj):
        return "h36m", H36M_NAMES
    if is_cmu_armature(obj):
        return foreign, CMU_NAMES
    return foreign, OTHER_NAMES


def choose_model(obj, mapping=None, allow_partial=False):
    """(bundled model name, why, its Retarget onto the armature) for Model: Auto (auto_choice).
    If the chosen model's skeleton cannot be mapped onto the armature, the other skeleton's model
    is tried."""
    first, why = auto_choice(obj, mapping)
    order = (first, foreign_model() if first == "h36m" else "h36m")
    refusal = None
    for name in order:
        try:
            target = rig.retarget_for(obj, get_model(name).skeleton, mapping, allow_partial)
            return name, why if name == order[0] else f"the {order[0]} skeleton does not map onto the armature", target
        except PVREDError as err:
            refusal = refusal or err
    raise refusal


def shortest_observed(mf):
    """The fewest observed model frames the model takes."""
    return int(mf.meta.get("observed_min", MIN_OBSERVED))


def get_engine(model):
    """The numpy engine of a model (built once per loaded model file)."""
    mf = get_model(model)
    key = ("engine", id(mf))
    if key not in _cache:
        _cache[key] = Engine(mf)
    return _cache[key]


# The bundled in-between networks (Fill Gap), one per skeleton: gap_<skeleton name>.npz
GAP_PREFIX = "gap_"


def gap_model_for(model_file):
    """The bundled in-between network (core/inbetween.GapModel) for a model's skeleton: the one
    whose skeleton has the same joints; None where no bundled one has (Fill Gap then fills with
    the Hermite curve alone)."""
    skel = get_model(model_file).skeleton
    path = os.path.join(MODELS_DIR, GAP_PREFIX + skel.name + ".npz")
    if not os.path.isfile(path):
        return None
    key = ("gap", path, os.path.getmtime(path))
    if key not in _cache:
        _cache[key] = inbetween.load_gap_model(path)
    gap = _cache[key]
    return gap if same_joints(gap.skeleton, skel) else None


def same_joints(a, b):
    """Whether two skeletons have the same joints in the same tree."""
    return a.joint_names == b.joint_names and list(a.parents) == list(b.parents)


def clear_cache():
    """Forget every loaded model file and engine (a model file changed on disk is reloaded anyway)."""
    _cache.clear()
