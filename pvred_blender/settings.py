"""The Extend Motion settings: the properties the sidebar's property group and the operators share,
and how they are drawn (one function for the sidebar and the redo panel, so both list them in
one order, with the seconds beside the frames, and grey out what the active rig cannot use; its
tooltip, the property's description, says why)."""
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from .core import rigify_layout

# Settings a Rigify rig cannot use: its controls are keyed together, every frame (the API refuses
# them on such a rig, scene_checks.bones_to_key); their descriptions say so.
NOT_ON_RIGIFY = ("blend", "selected_only", "unmapped", "reduce_keys", "tolerance")
RIGIFY_NOTE = " (not on a Rigify rig: its controls are keyed together, every frame)"

MODEL_ITEMS = (
    ("auto", "Auto", "Human3.6M on the Human3.6M armature (research use only), CMU + Extra on every other rig"),
    ("h36m", "Human3.6M", "The bundled PVRED trained on Human3.6M (32-joint skeleton, 25 fps): research use only"),
    ("cmu", "CMU", "The bundled PVRED trained on CMU mocap's training files (38-joint skeleton, 60 fps; the paper's "
     "CMU tables): free for commercial use"),
    ("cmu_extra", "CMU + Extra", "The CMU model fine-tuned with more kinds of CMU motion (dance, swordplay, "
     "basketball, jumps; 38-joint skeleton, 60 fps): free for commercial use"),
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
    ("end", "After Last Key", "Predict after the mapped bones' last key"),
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
                                 description="What animated bones outside the bone mapping do"
                                 + RIGIFY_NOTE, **opts),
        "selected_only": BoolProperty(name="Selected Only", default=False,
                                      description="Key only the selected bones (the network still reads the whole "
                                      "body)" + RIGIFY_NOTE, **opts),
        "root_motion": EnumProperty(name="Root", items=ROOT_ITEMS, default="continue",
                                    description="Whether the character travels or stays on the spot", **opts),
        "blend": FloatProperty(name="Blend", description="Seconds over which the new keys ease from the old motion "
                               "(the keys being replaced, or the held pose; the root's travel goes on) into the "
                               "prediction; 0 = none" + RIGIFY_NOTE,
                               default=0.0, min=0.0, soft_max=2.0, unit="TIME_ABSOLUTE", subtype="TIME_ABSOLUTE",
                               **opts),
        "reduce_keys": BoolProperty(name="Reduce Keys", default=False,
                                    description="Keep only the keys the curves need to play the prediction within "
                                    "the tolerance: a few editable Bezier keys per second instead of every frame"
                                    + RIGIFY_NOTE,
                                    **opts),
        "tolerance": FloatProperty(name="Tolerance", description="How far, in degrees, the reduced keys may play "
                                   "from the prediction" + RIGIFY_NOTE, default=1.0, min=0.01, max=180.0,
                                   soft_max=5.0, **opts),
        "self_check": BoolProperty(name="Self-Check", default=True,
                                   description="Test the network on the action's own earlier motion first and "
                                   "lean on holding the pose or Linear continuation where it did worse there, as far "
                                   "as the model file trusts that test (CMU + Extra, Auto's model for most rigs: over "
                                   "the first 0.3 s, on all but the hands, wrists, feet and toes; the Human3.6M and "
                                   "CMU files: not at all); a still pose is held",
                                   **opts),
        "mark": BoolProperty(name="Mark Keys", default=True,
                             description="Give the new keys the Generated keyframe type (Jitter before Blender 4.2) "
                             "and put a PVRED marker on the first new frame", **opts),
    }


SETTINGS = tuple(settings_properties())



def is_rigify_armature(obj):
    """A Rigify-generated armature (cheap enough for every redraw: names only)."""
    return obj is not None and obj.type == "ARMATURE" and rigify_layout.is_rigify(obj.data.bones.keys())


def model_fps(settings, obj):
    """The chosen bundled model's frame rate for the seconds shown (Auto: the model api.auto_choice
    picks for the active armature); None for a model file."""
    import pvred_blender.api as api  # lazily: the model's metadata is read once and cached
    name = settings.model
    if name == api.AUTO:
        name = api.auto_choice(obj)[0] if obj is not None and obj.type == "ARMATURE" else api.foreign_model()
    return api.get_model(name).meta["fps"] if name in api.BUNDLED else None


def _prop(layout, holder, name, greyed, beside=None):
    """One setting, greyed out where the rig cannot use it, with its value in the other unit
    beside it (frames are what Blender counts, seconds what a person thinks in)."""
    row = layout.row(align=True)
    row.enabled = name not in greyed
    row.prop(holder, name)
    if beside:
        row.label(text=beside)


def shown_settings(holder):
    """The names of the settings drawn for these values, in the order they are drawn."""
    names = ["model", "model_path", "frames", "observed", "start", "observed_range", "range_start", "range_end",
             "root_motion", "blend", "selected_only", "key_every", "unmapped", "reduce_keys", "tolerance",
             "self_check", "mark"]
    hidden = set()
    if holder.model != "FILE":
        hidden.add("model_path")
    if holder.observed_range != "FRAMES":
        hidden.update(("range_start", "range_end"))
    if not holder.reduce_keys:
        hidden.add("tolerance")
    return [n for n in names if n not in hidden]


def draw_settings(layout, holder, context):
    """Draw the settings of `holder` (the sidebar's property group or an operator) for the
    context's scene and active object."""
    layout.use_property_split = True  # labels left, values right: readable at the default width
    layout.use_property_decorate = False
    render = context.scene.render
    fps = render.fps / render.fps_base
    obj = context.active_object
    greyed = NOT_ON_RIGIFY if is_rigify_armature(obj) else ()
    per_second = model_fps(holder, obj)
    # the frames' seconds beside them (Blend shows its own seconds; a unit beside it cut its value)
    beside = {"frames": f"{holder.frames / fps:.2f} s",
              "observed": f"{holder.observed / per_second:.2f} s" if per_second else None}
    for name in shown_settings(holder):
        _prop(layout, holder, name, greyed, beside.get(name))
