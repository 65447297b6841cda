"""Operators: thin wrappers around pvred_blender.api (the batch mode calls the same functions)."""
import dataclasses

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

# By the absolute name, not `from . import api`: batch mode imports `pvred_blender.api`, and
# register() makes that name find this package unless another copy (a repository on PYTHONPATH)
# was imported first. Either way the operators and batch mode share one package: one PVREDError
# class, one model cache. A relative import would load a second copy under bl_ext.<repo>.
import pvred_blender.api as api
import pvred_blender.compat as compat
import pvred_blender.preview as preview
from pvred_blender.core.errors import PVREDError
from pvred_blender.core.options import ExtendOptions

MODEL_ITEMS = (
    ("auto", "Auto", "Human3.6M on the Human3.6M armature (research use only), CMU on every other rig"),
    ("h36m", "Human3.6M", "The bundled PVRED trained on Human3.6M (32-joint skeleton, 25 fps): research use only"),
    ("cmu", "CMU", "The bundled PVRED trained on CMU mocap (38-joint skeleton, 60 fps)"),
    ("humanoid", "Humanoid", "The bundled PVRED trained on CMU and Human3.6M motion on the CMU skeleton (60 fps): "
     "research use only"),
    ("FILE", "File", "A .npz model file made by the project's trainer"),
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
    ("end", "After Last Key", "Predict after the action's last key"),
    ("current", "At Current Frame", "Predict after the current frame, replacing later keys of the mapped bones"),
)
RANGE_ITEMS = (
    ("ALL", "Whole Action", "Observe the action up to where the prediction starts"),
    ("PREVIEW", "Preview Range", "Observe the scene's preview range only and predict after its end, replacing later "
     "keys of the mapped bones"),
    ("FRAMES", "Frame Range", "Observe the frames From..To only and predict after To, replacing later keys of the "
     "mapped bones"),
)
ROOT_ITEMS = (
    ("continue", "Walk On", "The root keeps travelling at its last ground speed and heading, at its last height"),
    ("in_place", "In Place", "The root stays where it was on the ground, at the height it had: walking on the "
     "spot, for cycles and game clips"),
)


def settings_properties(options=frozenset()):
    """The Extend Motion settings, shared by the operator and the sidebar's property group."""
    opts = {"options": set(options)}
    return {
        "model": EnumProperty(name="Model", items=MODEL_ITEMS, default="auto",
                              description="Which trained network predicts the motion", **opts),
        "model_path": StringProperty(name="Model File", subtype="FILE_PATH",
                                     description="A .npz model file made by the project's trainer (Model: Model file)",
                                     **opts),
        # soft limits only: a typed 0 reaches the API and is refused in one line, not clamped to 1
        "frames": IntProperty(name="Frames", description="How many scene frames to predict (the panel shows the "
                              "seconds beside)", default=25, soft_min=1, soft_max=500, **opts),
        "observed": IntProperty(name="Context", description="The most model frames of motion the network looks back "
                                "at (Human3.6M: 25 per second, CMU: 60 per second; the panel shows the seconds). A "
                                "shorter action is observed whole", default=50, min=2, soft_max=200, **opts),
        "start": EnumProperty(name="Start", items=START_ITEMS, default="end",
                              description="Where the prediction starts", **opts),
        "observed_range": EnumProperty(name="Observe", items=RANGE_ITEMS, default="ALL",
                                       description="Which frames of the action the network observes", **opts),
        "range_start": IntProperty(name="From", description="First observed frame (Observe: Frame Range)",
                                   default=1, **opts),
        "range_end": IntProperty(name="To", description="Last observed frame; the prediction starts after it "
                                 "(Observe: Frame Range)", default=100, **opts),
        "key_every": IntProperty(name="Key Every", description="Key every Nth scene frame", default=1, soft_min=1,
                                 soft_max=10, **opts),
        "unmapped": EnumProperty(name="Other Bones", items=UNMAPPED_ITEMS, default="keep",
                                 description="What animated bones outside the bone mapping do", **opts),
        "selected_only": BoolProperty(name="Selected Only", default=False,
                                      description="Key only the selected bones (the network still reads the whole "
                                      "body)", **opts),
        "root_motion": EnumProperty(name="Root", items=ROOT_ITEMS, default="continue",
                                    description="Whether the character travels or stays on the spot", **opts),
        "blend": FloatProperty(name="Blend", description="Seconds over which the new keys ease from the old motion "
                               "(the keys being replaced, or the held pose; the root's travel goes on) into the "
                               "prediction; 0 = none",
                               default=0.0, min=0.0, soft_max=2.0, unit="TIME_ABSOLUTE", subtype="TIME_ABSOLUTE",
                               **opts),
        "reduce_keys": BoolProperty(name="Reduce Keys", default=False,
                                    description="Keep only the keys the curves need to play the prediction within "
                                    "the tolerance: a few editable Bezier keys per second instead of every frame",
                                    **opts),
        "tolerance": FloatProperty(name="Tolerance", description="How far, in degrees, the reduced keys may play "
                                   "from the prediction", default=1.0, min=0.01, max=180.0, soft_max=5.0,
                                   **opts),
        "self_check": BoolProperty(name="Self-Check", default=True,
                                   description="Test the network on the action's own earlier motion first and "
                                   "lean on holding the pose or Linear continuation where it did worse there, as far "
                                   "as the model file trusts that test (the bundled CMU and Human3.6M files: not at "
                                   "all); a still pose is held",
                                   **opts),
        "mark": BoolProperty(name="Mark Keys", default=True,
                             description="Give the new keys the Generated keyframe type (Jitter before Blender 4.2) "
                             "and put a PVRED marker on the first new frame", **opts),
    }


SETTINGS = tuple(settings_properties())
SAME_NAMED = tuple(f.name for f in dataclasses.fields(ExtendOptions) if f.name in SETTINGS and f.name != "model")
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


def _selected_bones(op, obj):
    """Selected Bones Only: the selected bones' names (the API refuses those that follow no joint)."""
    if not op.selected_only or obj is None or obj.type != "ARMATURE":
        return None
    return [pb.name for pb in obj.pose.bones if compat.is_selected(pb)]


def _observe_range(op, context):
    if op.observed_range == "PREVIEW":
        scene = context.scene
        if not scene.use_preview_range:
            raise PVREDError("Observe is Preview Range but the scene has none: turn it on (the clock button "
                             "beside the Timeline's Start and End) or observe a Frame Range")
        return (float(scene.frame_preview_start), float(scene.frame_preview_end))
    if op.observed_range == "FRAMES":
        return (float(op.range_start), float(op.range_end))
    return None


def tag_redraw(context):
    """Redraw every editor of the window, so the new keys show at once (without it the Dope Sheet
    kept its old picture until something else redrew it). Returns the areas tagged."""
    screen = getattr(context, "screen", None)
    areas = list(screen.areas) if screen is not None else []
    for area in areas:
        area.tag_redraw()
    return areas


class PVRED_OT_extend_motion(bpy.types.Operator):
    """Predict the next frames of the active armature's action with PVRED and key them"""
    bl_idname = "pvred.extend_motion"
    bl_label = "Extend Motion"
    bl_options = {"REGISTER", "UNDO"}
    __annotations__ = settings_properties(OPERATOR_OPTIONS)

    # no poll: execute checks the context itself, so a wrong selection gets a clear message

    def execute(self, context):
        return _run_extension(self, context, api.extend_motion)

    def draw(self, context):
        draw_settings(self.layout, self)


def draw_settings(layout, op):
    """The redo panel: the settings that apply (no Model File row unless Model is File)."""
    layout.use_property_split = True
    layout.use_property_decorate = False
    hidden = set()
    if op.model != "FILE":
        hidden.add("model_path")
    if op.observed_range != "FRAMES":
        hidden.update(("range_start", "range_end"))
    if not op.reduce_keys:
        hidden.add("tolerance")
    for name in SETTINGS:
        if name not in hidden:
            layout.prop(op, name)


def _options(op, context, obj):
    """The ExtendOptions of the operator's settings: those named like an option are copied, the
    others turned into the option they stand for."""
    wm = context.window_manager
    values = {name: getattr(op, name) for name in SAME_NAMED}
    values.update(model=_model_arg(op.model, op.model_path), bones=_selected_bones(op, obj),
                  observe_range=_observe_range(op, context), reduce=op.tolerance if op.reduce_keys else None,
                  progress=lambda f: wm.progress_update(int(100 * f)))
    return ExtendOptions(**values)


def _run_extension(op, context, call):
    """Extend Motion or its preview with the operator's settings (the sidebar's where not given):
    the API's report line, and every editor redrawn after a success."""
    _settings_from_sidebar(op, context, SETTINGS)
    obj = context.active_object
    wm = context.window_manager

    def run():
        api.check_object(obj)  # before the settings' own checks: a mesh is named as such first
        return call(obj, op.frames, context=context, options=_options(op, context, obj))
    wm.progress_begin(0, 100)
    try:
        result = _reported(op, run, lambda summary: summary["report"])
    finally:
        wm.progress_end()
    if result == {"FINISHED"}:
        _settings_to_sidebar(op, context)
        tag_redraw(context)
    return result


def _settings_to_sidebar(op, context):
    """After a run (a redo too) the sidebar shows the settings that made the keys."""
    settings = getattr(context.scene, "pvred", None)
    if settings is not None:
        for name in SETTINGS:
            if getattr(settings, name) != getattr(op, name):
                setattr(settings, name, getattr(op, name))


class PVRED_OT_preview_motion(bpy.types.Operator):
    """Extend Motion so that it can be taken back: the prediction plays on the armature until
    Apply keeps it or Discard puts the action back as it was"""
    bl_idname = "pvred.preview_motion"
    bl_label = "Preview Extend Motion"
    bl_options = {"REGISTER", "UNDO"}
    __annotations__ = settings_properties(OPERATOR_OPTIONS)

    def execute(self, context):
        return _run_extension(self, context, preview.preview_motion)

    def draw(self, context):
        draw_settings(self.layout, self)


def _preview_step(op, context, call):
    result = _reported(op, lambda: call(context.active_object), lambda line: line)
    if result == {"FINISHED"}:
        tag_redraw(context)
    return result


class PVRED_OT_apply_preview(bpy.types.Operator):
    """Keep the previewed keys"""
    bl_idname = "pvred.apply_preview"
    bl_label = "Apply Preview"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        return _preview_step(self, context, preview.apply_preview)


class PVRED_OT_discard_preview(bpy.types.Operator):
    """Put the armature's action back as it was before the preview"""
    bl_idname = "pvred.discard_preview"
    bl_label = "Discard Preview"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        return _preview_step(self, context, preview.discard_preview)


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


classes = (PVRED_OT_extend_motion, PVRED_OT_preview_motion, PVRED_OT_apply_preview, PVRED_OT_discard_preview,
           PVRED_OT_create_armature, PVRED_OT_detect_mapping, PVRED_OT_clear_mapping)
