"""Extend Motion's and Fill Gap's settings: a frozen dataclass each, each checked in one place
(check_extension, check_fill).

The operator builds ExtendOptions from its own properties, batch users pass the same names as
keywords to api.extend_motion. Each kind of value has one checking helper, so a yes/no setting
accepts the same types everywhere and a number the same range rules. No bpy here: the scene's
frame rate comes in as a number.
"""
import dataclasses
import math
from typing import Callable, Optional

import numpy as np

from .errors import PVREDError
from .fallback import MODES as UNMAPPED_MODES
from .planning import ROOT_MOTION as ROOT_MOTIONS

# the most scene time one call predicts: two minutes is about 1.15 million keys on a 40-bone rig at
# 60 fps (Blender holds each in about 72 bytes); an hour at 25 fps took 1.6 GB in bpy 5.0 (measured)
MAX_SECONDS = 120.0
STARTS = ("end", "current")
_NUMBER = (int, float, np.integer, np.floating)


@dataclasses.dataclass(frozen=True)
class ExtendOptions:
    """Every setting of Extend Motion but the armature and the number of frames (api.extend_motion
    documents each)."""
    model: object = "auto"           # "auto", a bundled name, a model file's path or a ModelFile
    observed: Optional[int] = None   # at most this many model frames of context (None: the model's)
    start: str = "end"               # "end": after the mapped bones' last key; "current": after the frame
    key_every: int = 1               # key every Nth scene frame
    progress: Optional[Callable] = None  # callable(fraction)
    mapping: object = None           # None, a preset name or a {joint: bone} dict
    unmapped: str = "keep"           # what animated bones outside the mapping do
    allow_partial: bool = False      # extend only the bones found, not refuse
    bones: Optional[tuple] = None    # key only these mapped bones (names); None: all
    observe_range: Optional[tuple] = None  # (first, last) scene frames observed
    root_motion: str = "continue"    # "continue" or "in_place"
    blend: float = 0.0               # seconds of easing from the old motion into the prediction
    mark: bool = True                # keyframe type and a PVRED marker on the new keys
    reduce: Optional[float] = None   # key reduction tolerance in degrees; None: every frame
    self_check: bool = True          # test the network on the action's own earlier frames


def options_from(settings, kind=None):
    """ExtendOptions (or `kind`, FillOptions) from keyword settings; PVREDError with one line
    naming an unknown one."""
    kind = kind or ExtendOptions
    names = [f.name for f in dataclasses.fields(kind)]
    unknown = [k for k in settings if k not in names]
    if unknown:
        raise PVREDError(f"unknown setting {unknown[0]!r}: the settings are {', '.join(names)}")
    return kind(**settings)


def whole_number(value, what, lowest, highest=None, why=""):
    """value as an int in [lowest, highest], or PVREDError with one line naming `what` (and,
    after the bounds, `why`)."""
    if isinstance(value, bool) or not isinstance(value, _NUMBER) or not math.isfinite(value) \
            or value != int(value):
        raise PVREDError(f"{what} must be a whole number, got {value!r}")
    if value < lowest or (highest is not None and value > highest):
        bound = f"at least {lowest}" if highest is None else f"between {lowest} and {highest}"
        raise PVREDError(f"{what} must be {bound}{why}, got {int(value)}")
    return int(value)


def switch(value, name):
    """value as a bool, or PVREDError with one line unless it is True or False (numpy's bools too)."""
    if not isinstance(value, (bool, np.bool_)):
        raise PVREDError(f"{name} must be True or False, got {value!r} ({type(value).__name__})")
    return bool(value)


def one_of(value, name, choices):
    """value, or PVREDError with one line unless it is one of `choices`."""
    if not isinstance(value, str) or value not in choices:
        raise PVREDError(f"{name} must be one of {', '.join(choices)}, got {value!r}")
    return value


def real_number(value, refusal, lowest, highest, lowest_allowed=True):
    """value as a float in [lowest, highest] ((lowest, highest] unless lowest_allowed), or
    PVREDError with the one line `refusal`."""
    inside = not isinstance(value, bool) and isinstance(value, _NUMBER) and math.isfinite(value) and \
        (lowest <= value if lowest_allowed else lowest < value) and value <= highest
    if not inside:
        raise PVREDError(refusal)
    return float(value)


def frame_pair(value):
    """(first, last) as floats, the first before the last, or PVREDError with one line."""
    try:
        if any(isinstance(x, (str, bytes, bool)) for x in value):
            raise TypeError
        first, last = (float(x) for x in value)
    except (TypeError, ValueError):
        raise PVREDError(f"observe_range must be two frame numbers (first, last), got {value!r}") from None
    if not (math.isfinite(first) and math.isfinite(last) and first < last):
        raise PVREDError(f"the observed frame range (observe_range; the panel's From and To) must run from an "
                         f"earlier frame to a later one, got {first:g} to {last:g}")
    return first, last


def read_range(frame_start, frame_end):
    """(frame_start, frame_end) as floats, the start at or before the end (api.read_clip), or
    PVREDError with one line."""
    try:
        if isinstance(frame_start, bool) or isinstance(frame_end, bool):
            raise TypeError
        first, last = float(frame_start), float(frame_end)
        if not (math.isfinite(first) and math.isfinite(last)):
            raise ValueError
    except (TypeError, ValueError):
        raise PVREDError(f"read_clip: frame_start and frame_end must be frame numbers, got {frame_start!r}, "
                         f"{frame_end!r}") from None
    if first > last:
        raise PVREDError(f"read_clip: frame_start must be at or before frame_end, got {first:g} to {last:g}")
    return first, last


def bone_names(value):
    """A tuple of distinct bone names, or PVREDError with one line."""
    if isinstance(value, str):
        raise PVREDError(f"bones must be a list of bone names, got {value!r}")
    names = tuple(dict.fromkeys(value)) if isinstance(value, (list, tuple, set, frozenset)) else None
    if names is None or not all(isinstance(b, str) for b in names):
        raise PVREDError("bones must be a list of bone names")
    if not names:
        raise PVREDError("no bones selected: select the bones to key, or turn off Selected Only (the PVRED panel)")
    return names


def check_extension(frames, scene_fps, options):
    """(frames as an int, the options with every value checked and normalised); PVREDError with
    one line for the first bad one. scene_fps bounds the frame count (MAX_SECONDS)."""
    o = options
    frames = whole_number(frames, "frames to predict", 1, int(MAX_SECONDS * scene_fps),
                          f" ({MAX_SECONDS / 60:g} minutes at this scene's frame rate)")
    key_every = whole_number(o.key_every, "key every", 1)
    observed = None if o.observed is None else whole_number(o.observed, "observed frames", 2)
    allow_partial = switch(o.allow_partial, "allow_partial")
    if o.progress is not None and not callable(o.progress):
        raise PVREDError(f"progress must be a callable taking a fraction, got {o.progress!r}")
    start = one_of(o.start, "start", STARTS)
    unmapped = one_of(o.unmapped, "unmapped bones", UNMAPPED_MODES)
    reduce = None if o.reduce is None else real_number(
        o.reduce, f"reduce must be a tolerance in degrees above 0 and at most 180, or None, got {o.reduce!r}",
        0.0, 180.0, lowest_allowed=False)
    root_motion = one_of(o.root_motion, "root_motion", ROOT_MOTIONS)
    mark, self_check = switch(o.mark, "mark"), switch(o.self_check, "self_check")
    blend = real_number(o.blend, f"blend must be a number of seconds from 0 to {MAX_SECONDS:g}, got {o.blend!r}",
                        0.0, MAX_SECONDS)
    observe_range = None if o.observe_range is None else frame_pair(o.observe_range)
    if observe_range is not None and start != "end":
        raise PVREDError("give either observe_range or start='current': the prediction starts after the range's "
                         "last frame")
    bones = None if o.bones is None else bone_names(o.bones)
    return frames, dataclasses.replace(
        o, key_every=key_every, observed=observed, allow_partial=allow_partial, start=start, unmapped=unmapped,
        reduce=reduce, root_motion=root_motion, mark=mark, self_check=self_check, blend=blend,
        observe_range=observe_range, bones=bones)


# Fill Gap (api.fill_gap): the longest gap it fills, and its settings
MAX_GAP_SECONDS = 4.0
FILL_METHODS = ("auto", "hermite")  # auto: the in-between network where the skeleton has one


def gap_too_long(first, last, scene_fps):
    """The gap's length in seconds where it is longer than Fill Gap fills, else None."""
    seconds = (last - first) / scene_fps
    return seconds if seconds > MAX_GAP_SECONDS + 1e-9 else None


@dataclasses.dataclass(frozen=True)
class FillOptions:
    """Every setting of Fill Gap but the armature and the gap's frames (api.fill_gap documents each)."""
    model: object = "auto"
    mapping: object = None
    allow_partial: bool = False
    bones: Optional[tuple] = None
    key_every: int = 1
    mark: bool = True
    reduce: Optional[float] = None
    method: str = "auto"
    gap_model: object = None         # an in-between model file (path or GapModel); None: the bundled one
    progress: Optional[Callable] = None


def check_fill(first, last, scene_fps, options):
    """((first, last) as floats, the options checked); PVREDError with one line for the first bad one."""
    o = options
    for name, value in (("first", first), ("last", last)):
        if isinstance(value, bool) or not isinstance(value, _NUMBER) or not math.isfinite(value):
            raise PVREDError(f"the gap's {name} frame must be a frame number, got {value!r}")
    first, last = float(first), float(last)
    if first >= last:
        raise PVREDError(f"the gap's first frame ({first:g}) must come before its last ({last:g})")
    if math.ceil(last - 1e-6) - math.floor(first + 1e-6) < 2:
        raise PVREDError(f"no whole frame lies between frames {first:g} and {last:g}: there is no gap to fill")
    seconds = gap_too_long(first, last, scene_fps)
    if seconds is not None:
        raise PVREDError(f"the gap from frame {first:g} to {last:g} is {seconds:.1f} s long: "
                         f"Fill Gap fills at most {MAX_GAP_SECONDS:g} s ({MAX_GAP_SECONDS * scene_fps:g} frames "
                         f"at this scene's rate)")
    if o.progress is not None and not callable(o.progress):
        raise PVREDError(f"progress must be a callable taking a fraction, got {o.progress!r}")
    reduce = None if o.reduce is None else real_number(
        o.reduce, f"reduce must be a tolerance in degrees above 0 and at most 180, or None, got {o.reduce!r}",
        0.0, 180.0, lowest_allowed=False)
    return (first, last), dataclasses.replace(
        o, allow_partial=switch(o.allow_partial, "allow_partial"), key_every=whole_number(o.key_every, "key every", 1),
        mark=switch(o.mark, "mark"), reduce=reduce, method=one_of(o.method, "method", FILL_METHODS),
        bones=None if o.bones is None else bone_names(o.bones))
