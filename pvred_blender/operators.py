"""Operators: thin wrappers around pvred_blender.api (the batch mode calls the same functions)."""
import dataclasses

import bpy
from bpy.props import EnumProperty, FloatProperty, StringProperty

# By the absolute name, not `from . import api`: batch mode imports `pvred_blender.api`, and
# register() makes that name find this package unless another copy (a repository on PYTHONPATH)
# was imported first. Either way the operators and batch mode share one package: one PVREDError
# class, one model cache. A relative import would load a second copy under bl_ext.<repo>.
import pvred_blender.api as api
import pvred_blender.compat as compat
import pvred_blender.preview as preview
import pvred_blender.settings as extend_settings
from pvred_blender.core.errors import PVREDError
from pvred_blender.core.options import ExtendOptions, FillOptions
from pvred_blender.settings import MODEL_ITEMS, PRESET_ITEMS, SETTINGS, settings_properties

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


def report_lines(summary):
    """What an extension reports: the full report (the Info editor keeps it), then the short
    status line, last, so that the status bar shows it (it shows the latest report)."""
    return summary["report"], summary["status"]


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


class _Extending:
    """What Extend Motion and its preview share: a script's call (execute, the redo panel's too)
    runs its parts at once; a click (invoke) runs them one per timer tick (_start_steps); the
    redo panel draws the sidebar's rows in its order. `steps`: the API's steps generator."""
    bl_options = {"REGISTER", "UNDO"}
    steps = None

    # no poll: execute checks the context itself, so a wrong selection gets a clear message

    def begin(self, context):
        return _begin(self, context, self.steps())

    def execute(self, context):
        try:
            return _finish(self, context, api.run_steps(self.begin(context)))
        except Exception as err:
            return _failed(self, context, err)

    def invoke(self, context, event):
        return _start_steps(self, context)

    def modal(self, context, event):
        return _next_step(self, context, event)

    def cancel(self, context):  # Blender stops it (its window closed, a file loaded): as Esc does
        if id(self) in _RUNNING:
            _stop(self, context).close()
            context.window_manager.progress_end()

    def draw(self, context):
        extend_settings.draw_settings(self.layout, self, context)


class PVRED_OT_extend_motion(_Extending, bpy.types.Operator):
    """Predict the next frames of the active armature's action with PVRED and key them"""
    bl_idname = "pvred.extend_motion"
    bl_label = "Extend Motion"
    __annotations__ = settings_properties(OPERATOR_OPTIONS)

    @staticmethod
    def steps():
        return api.extension_steps


def _options(op, context, obj):
    """The ExtendOptions of the operator's settings: those named like an option are copied, the
    others turned into the option they stand for."""
    values = {name: getattr(op, name) for name in SAME_NAMED}
    values.update(observe_range=_observe_range(op, context), **_common_options(op, context, obj))
    return ExtendOptions(**values)


def _common_options(op, context, obj):
    """The options Extend Motion and Fill Gap take alike from their operators' settings."""
    wm = context.window_manager
    return dict(model=_model_arg(op.model, op.model_path), bones=_selected_bones(op, obj),
                reduce=op.tolerance if op.reduce_keys else None, progress=lambda f: wm.progress_update(int(100 * f)))


def _started(op, context, names, doing):
    """The active object, once the operator's settings not given are the sidebar's (names), its
    progress is begun (_finish and _failed end it) and the object is checked: before the
    settings' own checks, so a mesh is named as such first."""
    _settings_from_sidebar(op, context, names)
    obj = context.active_object
    context.window_manager.progress_begin(0, 100)
    api.check_object(obj, doing=doing)
    return obj


def _begin(op, context, steps_of):
    """The call's steps with the operator's settings."""
    obj = _started(op, context, SETTINGS, "extend")
    return steps_of(obj, op.frames, context=context, options=_options(op, context, obj))


def _finish(op, context, summary):
    """A call done: its full report then its status line, the sidebar showing its settings, every
    editor redrawn."""
    context.window_manager.progress_end()
    for line in report_lines(summary):
        op.report({"INFO"}, line)
    _settings_to_sidebar(op, context, getattr(op, "shared_settings", SETTINGS))
    tag_redraw(context)
    return {"FINISHED"}


def _failed(op, context, err):
    """A refusal (PVREDError) reported in its one line, or a failure raised on, the progress ended
    either way."""
    context.window_manager.progress_end()
    if not isinstance(err, PVREDError):
        raise err
    op.report({"ERROR"}, str(err))
    return {"CANCELLED"}


# A click runs the call as a modal operator, one part per timer tick (api.extension_steps), so
# the window redraws its progress between parts and Esc can stop it before anything is written.
_RUNNING = {}  # operator instance id -> (steps generator, timer)


def _start_steps(op, context):
    """invoke: the first part at once (a refusal is reported now), the rest from timer ticks."""
    if context.window is None:  # no window to tick in (a script's INVOKE_DEFAULT in background)
        return op.execute(context)
    try:
        steps = op.begin(context)
        next(steps)
    except StopIteration as done:
        return _finish(op, context, done.value)
    except Exception as err:
        return _failed(op, context, err)
    wm = context.window_manager
    _RUNNING[id(op)] = (steps, wm.event_timer_add(0.01, window=context.window))
    wm.modal_handler_add(op)
    return {"RUNNING_MODAL"}


def _stop(op, context):
    steps, timer = _RUNNING.pop(id(op))
    context.window_manager.event_timer_remove(timer)
    return steps


def _next_step(op, context, event):
    """modal: Esc stops the call with nothing changed; a timer tick runs its next part; every other
    event waits (the scene must not change under the call)."""
    if event.type == "ESC":
        _stop(op, context).close()  # the parts not run yet write nothing (a preview's copy goes too)
        context.window_manager.progress_end()
        op.report({"WARNING"}, f"{op.bl_label} cancelled: nothing was changed")
        return {"CANCELLED"}
    if event.type != "TIMER" or id(op) not in _RUNNING:
        return {"RUNNING_MODAL"}
    try:
        next(_RUNNING[id(op)][0])
    except StopIteration as done:
        _stop(op, context)
        return _finish(op, context, done.value)
    except Exception as err:  # the timer ends too
        _stop(op, context).close()
        return _failed(op, context, err)
    return {"RUNNING_MODAL"}


def _settings_to_sidebar(op, context, names=SETTINGS):
    """After a run (a redo too) the sidebar shows the settings that made the keys."""
    settings = getattr(context.scene, "pvred", None)
    if settings is not None:
        for name in names:
            if getattr(settings, name) != getattr(op, name):
                setattr(settings, name, getattr(op, name))


class PVRED_OT_preview_motion(_Extending, bpy.types.Operator):
    """Extend Motion so that it can be taken back: the prediction plays on the armature until
    Apply keeps it or Discard puts the action back as it was"""
    bl_idname = "pvred.preview_motion"
    bl_label = "Preview Extend Motion"
    __annotations__ = settings_properties(OPERATOR_OPTIONS)

    @staticmethod
    def steps():
        return preview.preview_steps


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
        return _reported(self, lambda: api.clear_mapping(obj), lambda summary: summary["report"])


# Fill Gap: the sidebar's settings it shares with Extend Motion (the rest are Extend Motion's own)
FILL_SETTINGS = ("model", "model_path", "selected_only", "key_every", "reduce_keys", "tolerance", "mark")
FILL_METHOD_ITEMS = (
    ("auto", "Auto", "A Hermite curve through the gap's ends with the motion's own slopes, corrected by the "
     "skeleton's in-between network where one is bundled"),
    ("hermite", "Hermite", "The Hermite curve alone"),
)


def _fill_properties():
    shared = settings_properties(OPERATOR_OPTIONS)
    props = {name: shared[name] for name in FILL_SETTINGS}
    props.update(
        first_frame=FloatProperty(name="First", default=0.0, options=OPERATOR_OPTIONS,
                                description="The key before the gap (with Last 0 as well: the keys on either side of "
                                "the current frame, or the two selected keys)"),
        last_frame=FloatProperty(name="Last", default=0.0, options=OPERATOR_OPTIONS,
                                 description="The key after the gap"),
        method=EnumProperty(name="Method", items=FILL_METHOD_ITEMS, default="auto", options=OPERATOR_OPTIONS,
                            description="How the gap is filled"))
    return props


class _Filling(_Extending):
    """Fill Gap and its preview: the keys strictly between two frames (api.fill_steps)."""
    shared_settings = FILL_SETTINGS

    def begin(self, context):
        obj = _started(self, context, FILL_SETTINGS, "fill")
        if not (self.first_frame or self.last_frame):  # the gap around the current frame, as keyed
            scene = context.scene
            self.first_frame, self.last_frame = api.gap_in_view(obj, scene.frame_current, _selected_bones(self, obj),
                                                                api.scene_fps(scene),
                                                                model=_model_arg(self.model, self.model_path))
        options = FillOptions(key_every=self.key_every, mark=self.mark, method=self.method,
                              **_common_options(self, context, obj))
        return self.steps()(obj, self.first_frame, self.last_frame, context=context, options=options)

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        for name in ("first_frame", "last_frame", "method", "model", "model_path", "selected_only", "key_every",
                     "reduce_keys", "tolerance", "mark"):
            if (name != "model_path" or self.model == "FILE") and (name != "tolerance" or self.reduce_keys):
                layout.prop(self, name)


class PVRED_OT_fill_gap(_Filling, bpy.types.Operator):
    """Key the frames between two keys with motion that joins both sides: the gap around the current
    frame, or between the two selected keys"""
    bl_idname = "pvred.fill_gap"
    bl_label = "Fill Gap"
    __annotations__ = _fill_properties()

    @staticmethod
    def steps():
        return api.fill_steps


class PVRED_OT_preview_fill(_Filling, bpy.types.Operator):
    """Fill Gap so that it can be taken back: Apply keeps it, Discard puts the action back as it was"""
    bl_idname = "pvred.preview_fill"
    bl_label = "Preview Fill Gap"
    __annotations__ = _fill_properties()

    @staticmethod
    def steps():
        return preview.preview_fill_steps


classes = (PVRED_OT_extend_motion, PVRED_OT_preview_motion, PVRED_OT_fill_gap, PVRED_OT_preview_fill,
           PVRED_OT_apply_preview, PVRED_OT_discard_preview, PVRED_OT_create_armature, PVRED_OT_detect_mapping,
           PVRED_OT_clear_mapping)
