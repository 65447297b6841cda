"""Operators: thin wrappers around pvred_blender.api (the batch mode calls the same functions)."""
import bpy
from bpy.props import EnumProperty, IntProperty, StringProperty

# By the absolute name, not `from . import api`: batch mode imports `pvred_blender.api`, and
# register() makes that name find this package unless another copy (a repository on PYTHONPATH)
# was imported first. Either way the operators and batch mode share one package: one PVREDError
# class, one model cache. A relative import would load a second copy under bl_ext.<repo>.
import pvred_blender.api as api
from pvred_blender.core.errors import PVREDError

MODEL_ITEMS = (
    ("auto", "Auto", "Human3.6M on the Human3.6M armature, CMU on every other rig (it continues motion it was "
     "not trained on better)"),
    ("h36m", "Human3.6M (bundled)", "PVRED trained on Human3.6M, 32-joint skeleton"),
    ("cmu", "CMU (bundled)", "PVRED trained on CMU mocap, 38-joint skeleton"),
    ("FILE", "Model file", "A .npz model file made by the project's trainer"),
)
UNMAPPED_ITEMS = (
    ("keep", "Leave Alone", "Animated bones outside the mapping keep their curves"),
    ("hold", "Hold", "Key bones outside the mapping at their last value"),
    ("damped", "Damped Velocity", "Continue bones outside the mapping with their last velocity, slowing to a stop"),
)
PRESET_ITEMS = (
    ("AUTO", "Detect", "A naming preset that maps the whole body, else automatic mapping"),
    ("auto", "Automatic", "Body parts found from bone names and the bone tree (Rigify, CC_Base, Unreal, Biped, "
     "VRM, UpperLeg_L, ...)"),
    ("dataset", "Model Joint Names",
     "Bones named like the model's joints (armatures made here, or the model's BVH files)"),
    ("cmu_bvh", "CMU BVH", "The CMU database's BVH conversions (Hips, LHipJoint, LeftUpLeg, ...)"),
    ("mixamo", "Mixamo", "Mixamo rigs (mixamorig:Hips, ...)"),
)
START_ITEMS = (
    ("end", "After last key", "Predict after the action's last key"),
    ("current", "At current frame", "Predict after the current frame, replacing later keys of the mapped bones"),
)


def settings_properties(options=frozenset()):
    """The Extend Motion settings, shared by the operator and the sidebar's property group."""
    opts = {"options": set(options)}
    return {
        "model": EnumProperty(name="Model", items=MODEL_ITEMS, default="auto", **opts),
        "model_path": StringProperty(name="Model File", subtype="FILE_PATH", **opts),
        # soft limits only: a typed 0 reaches the API and is refused in one line, not clamped to 1
        "frames": IntProperty(name="Frames", description="Scene frames to predict", default=25, soft_min=1,
                              soft_max=500, **opts),
        "observed": IntProperty(name="Observed", description="Model frames (25 fps) of context", default=50, min=2,
                                soft_max=200, **opts),
        "start": EnumProperty(name="Start", items=START_ITEMS, default="end", **opts),
        "key_every": IntProperty(name="Key Every", description="Key every Nth frame", default=1, soft_min=1,
                                 soft_max=10, **opts),
        "unmapped": EnumProperty(name="Other Bones", items=UNMAPPED_ITEMS, default="keep",
                                 description="What animated bones outside the bone mapping do", **opts),
    }


SETTINGS = tuple(settings_properties())
# An operator does not remember its last call's settings (SKIP_SAVE): what the caller does not
# give comes from the sidebar, every time, in _settings_from_sidebar (the one place that copies).
OPERATOR_OPTIONS = {"SKIP_SAVE"}


def _settings_from_sidebar(op, context, names):
    """Settings the caller did not give come from the sidebar's (the menus and the panel pass none)."""
    settings = getattr(context.scene, "pvred", None)
    if settings is not None:
        for name in names:
            if not op.properties.is_property_set(name):
                setattr(op, name, getattr(settings, name))


def _reported(op, call, message):
    """Run an API call for an operator: its one-line error, or message(result), goes to the report."""
    try:
        result = call()
    except PVREDError as err:
        op.report({"ERROR"}, str(err))
        return {"CANCELLED"}
    op.report({"INFO"}, message(result))
    return {"FINISHED"}


def _model_arg(model, path):
    return path if model == "FILE" else model


class PVRED_OT_extend_motion(bpy.types.Operator):
    """Predict the next frames of the active armature's action with PVRED and key them"""
    bl_idname = "pvred.extend_motion"
    bl_label = "Extend Motion"
    bl_options = {"REGISTER", "UNDO"}
    __annotations__ = settings_properties(OPERATOR_OPTIONS)

    # no poll: execute checks the context itself, so a wrong selection gets a clear message

    def execute(self, context):
        _settings_from_sidebar(self, context, SETTINGS)
        wm = context.window_manager
        wm.progress_begin(0, 100)
        try:
            return _reported(self, lambda: api.extend_motion(
                context.active_object, self.frames, _model_arg(self.model, self.model_path), observed=self.observed,
                start=self.start, key_every=self.key_every, unmapped=self.unmapped,
                progress=lambda f: wm.progress_update(int(100 * f))), lambda summary: summary["report"])
        finally:
            wm.progress_end()


class PVRED_OT_create_armature(bpy.types.Operator):
    """Add an armature with a model's skeleton, in its rest pose"""
    bl_idname = "pvred.create_armature"
    bl_label = "Add Model Armature"
    bl_options = {"REGISTER", "UNDO"}

    model: EnumProperty(name="Model", items=MODEL_ITEMS, default="h36m", options=OPERATOR_OPTIONS)
    model_path: StringProperty(name="Model File", subtype="FILE_PATH", options=OPERATOR_OPTIONS)

    def execute(self, context):
        _settings_from_sidebar(self, context, ("model", "model_path"))
        return _reported(self, lambda: api.create_armature(_model_arg(self.model, self.model_path)),
                         lambda obj: f"Added armature {obj.name} ({len(obj.data.bones)} bones)")


class PVRED_OT_detect_mapping(bpy.types.Operator):
    """Fill the active armature's bone list (model joint -> bone) from a naming preset"""
    bl_idname = "pvred.detect_mapping"
    bl_label = "Detect Bone Mapping"
    bl_options = {"REGISTER", "UNDO"}

    preset: EnumProperty(name="Preset", items=PRESET_ITEMS, default="AUTO")
    model: EnumProperty(name="Model", items=MODEL_ITEMS, default="h36m", options=OPERATOR_OPTIONS)
    model_path: StringProperty(name="Model File", subtype="FILE_PATH", options=OPERATOR_OPTIONS)

    def execute(self, context):
        _settings_from_sidebar(self, context, ("model", "model_path"))
        model = _model_arg(self.model, self.model_path)
        preset = None if self.preset == "AUTO" else self.preset
        return _reported(self, lambda: api.detect_mapping(context.active_object, model, preset),
                         lambda summary: summary["report"])


class PVRED_OT_clear_mapping(bpy.types.Operator):
    """Forget the active armature's bone list (Extend Motion then detects a preset each time)"""
    bl_idname = "pvred.clear_mapping"
    bl_label = "Clear Bone Mapping"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obj = context.active_object
        if obj is None or obj.type != "ARMATURE":
            self.report({"ERROR"}, "select an armature")
            return {"CANCELLED"}
        obj.pvred_mapping.pairs.clear()
        obj.pvred_mapping.skeleton = ""
        return {"FINISHED"}


classes = (PVRED_OT_extend_motion, PVRED_OT_create_armature, PVRED_OT_detect_mapping, PVRED_OT_clear_mapping)
