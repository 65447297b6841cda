"""Extend Motion on external motion (CMU mocap on a Character Creator "CC_Base" rig), in bpy 5.0:
.venv-bpy50/bin/python -m bench.external_motion [--data DIR] [--windows 8] [--files PATTERN] [--json OUT.json]
    [--observed N] [--clip-seconds S] [--model FILE ...]

The data (../shared/data/external/cc_base_cmu, or $PVRED_DATA/external/cc_base_cmu) is for
evaluation only: see its README.md. Method:
- Each file: empty factory scene, Blender's own BVH importer (update_scene_fps and
  update_scene_duration; default axes forward -Z, up Y). The imported armature is the active
  object, its action holds the motion (60 fps, 1 BVH unit = 1 cm = 1 Blender unit).
- Windows: per file numpy.random.RandomState(1234), up to --windows end frames k drawn with
  randint(lo, hi + 1): lo = the motion's first frame + 0.4 s of scene frames (the shortest
  observation Extend Motion accepts, 24 frames at 60 fps), hi = last frame - 1 s of frames (the
  continuation). Files 007_03 and later start with a T-pose frame: their motion starts one frame
  later, and that T-pose key is also deleted from the truncated copies, so no method observes it.
  Files too short for any window are skipped.
- Ground truth: world positions (armature world matrix @ evaluated pose bone head) of the 22
  EVAL_BONES at k + 80, 160, 320, 400, 560, 1000 ms (ms * scene fps / 1000, rounded), relative to
  the CC_Base_Hip head at the same frame, in metres. Error of a method at a horizon: mean over the
  bones of the Euclidean distance between predicted and true relative positions (CC_Base_Hip
  counts as one of the 22, always 0), then the mean over windows.
- Methods, each on a fresh copy of the action whose keys after k are deleted (the original action
  and the bones' rotation modes are restored afterwards):
  1. default call: extend_motion(obj, 1 s of frames) as a user calls it (no model, no mapping:
     Model Auto, automatic mapping, the self-check on); a refusal prints as the row. Then the same
     with self_check=False: plain PVRED. Every other model row runs with the self-check on.
  2. CMU model, automatic mapping: model="cmu", no mapping (it maps the same bones as the hand
     mapping below, and the upper neck to CC_Base_NeckTwist02). --model FILE adds such a row
     for another model file.
  3. CMU model, hand mapping: model="cmu", mapping=CC_BASE_TO_CMU. Mapped (22 joints): root,
     l/r femur, tibia, foot, toes, lowerback, upperback, thorax, lowerneck, head, l/r clavicle,
     humerus, radius, wrist. Unmapped (no CC_Base counterpart or not worth it): hip joints (one
     CC_Base_Pelvis holds both), upperneck, hands, fingers, thumbs, end sites.
  4. Human3.6M model, hand mapping: model="h36m", mapping=CC_BASE_TO_H36M. Mapped (18 joints):
     Hips, Left/Right UpLeg, Leg, Foot, ToeBase, Spine, Spine1, Neck, Head, Left/Right Shoulder,
     Arm, ForeArm, Hand. Unmapped: thumbs, wrist ends, end sites.
  5. Blender: Linear extrapolation: every F-curve's extrapolation set to LINEAR (no new keys).
  6. zero-velocity: the truncated copy as is (constant extrapolation holds the pose of frame k).
Tables: the locomotion (walk) files and all files; last column: the 400 ms error divided by
zero-velocity's.
"""
import argparse
import contextlib
import fnmatch
import glob
import io
import json
import os
import sys
import time

import bpy
import numpy as np

from bench.common import HORIZONS_MS, SEED, data_dir, horizon_frames
from pvred_blender import api, compat
from pvred_blender.core.errors import PVREDError

WINDOWS = 8
RATIO_MS = 400
OBSERVED_MIN_S = 0.4  # Extend Motion's shortest observation (10 model frames at 25 fps)
CONTINUATION_S = 1.0
# The importer keeps BVH units (centimetres) at its default global scale 1: the character's bone
# heads and tails span about 165 Blender units from toes to head (007_04), so 1 unit = 1 cm = 0.01 m.
METRES_PER_UNIT = 0.01
ROOT_BONE = "CC_Base_Hip"
EVAL_BONES = (ROOT_BONE, "CC_Base_Waist", "CC_Base_Spine01", "CC_Base_Spine02", "CC_Base_NeckTwist01", "CC_Base_Head") \
    + tuple(f"CC_Base_{s}_{b}" for s in "LR" for b in ("Thigh", "Calf", "Foot", "ToeBase",
                                                      "Clavicle", "Upperarm", "Forearm", "Hand"))
LOCOMOTION = ("002_01", "002_02", "005_01", "006_01") + tuple(f"007_{i:02d}" for i in range(1, 13))
FIRST_T_POSE_FILE = "007_03"  # this file and the later ones (by name) start with a T-pose frame

CC_BASE_TO_CMU = {"root": ROOT_BONE, "lowerback": "CC_Base_Waist", "upperback": "CC_Base_Spine01",
                  "thorax": "CC_Base_Spine02", "lowerneck": "CC_Base_NeckTwist01", "head": "CC_Base_Head"}
CC_BASE_TO_H36M = {"Hips": ROOT_BONE, "Spine": "CC_Base_Waist", "Spine1": "CC_Base_Spine02",
                   "Neck": "CC_Base_NeckTwist01", "Head": "CC_Base_Head"}
for _side, _name in (("l", "Left"), ("r", "Right")):
    _cc = f"CC_Base_{_side.upper()}_"
    CC_BASE_TO_CMU.update({f"{_side}femur": _cc + "Thigh", f"{_side}tibia": _cc + "Calf", f"{_side}foot": _cc + "Foot",
                           f"{_side}toes": _cc + "ToeBase", f"{_side}clavicle": _cc + "Clavicle",
                           f"{_side}humerus": _cc + "Upperarm", f"{_side}radius": _cc + "Forearm",
                           f"{_side}wrist": _cc + "Hand"})
    CC_BASE_TO_H36M.update({f"{_name}UpLeg": _cc + "Thigh", f"{_name}Leg": _cc + "Calf", f"{_name}Foot": _cc + "Foot",
                            f"{_name}ToeBase": _cc + "ToeBase", f"{_name}Shoulder": _cc + "Clavicle",
                            f"{_name}Arm": _cc + "Upperarm", f"{_name}ForeArm": _cc + "Forearm",
                            f"{_name}Hand": _cc + "Hand"})

AUTOMATIC = ", automatic mapping"
PLAIN = "default call, self-check off (plain PVRED)"
LINEAR = "Blender: Linear extrapolation"
METHODS = ["default call", PLAIN, "CMU model" + AUTOMATIC, "CMU model, hand mapping", "Human3.6M model, hand mapping",
           LINEAR, "zero-velocity"]  # --model FILE adds "FILE, automatic mapping"
ZERO_VELOCITY = METHODS[-1]


def default_data_dir():
    shared = data_dir()
    return os.path.join(shared, "external", "cc_base_cmu")


def scene_fps():
    return api.scene_fps(bpy.context.scene)


def import_bvh(path):
    """An empty factory scene holding the file's armature (active) at the file's frame rate."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    # the importer prints a line per zero-length bone (about 30 per file): keep the tables readable
    with contextlib.redirect_stdout(io.StringIO()):
        bpy.ops.import_anim.bvh(filepath=path, update_scene_fps=True, update_scene_duration=True)
    return bpy.context.view_layer.objects.active


def window_ends(obj, stem, n_windows):
    """(first frame of the motion, the drawn window end frames k); no k when the file is too short."""
    first, last = (int(round(f)) for f in obj.animation_data.action.curve_frame_range)
    if stem >= FIRST_T_POSE_FILE:
        first += 1
    lo = first + int(round(OBSERVED_MIN_S * scene_fps()))
    hi = last - int(round(CONTINUATION_S * scene_fps()))
    if hi < lo:
        return first, []
    rng = np.random.RandomState(SEED)
    return first, [int(k) for k in rng.randint(lo, hi + 1, size=min(n_windows, hi - lo + 1))]


def relative_positions(obj, frames):
    """(frames, bones, 3) evaluated bone heads relative to CC_Base_Hip's, in metres."""
    scene = bpy.context.scene
    out = []
    for f in frames:
        scene.frame_set(f)
        heads = np.array([tuple(obj.matrix_world @ obj.pose.bones[n].head) for n in EVAL_BONES])
        out.append((heads - heads[0]) * METRES_PER_UNIT)
    return np.array(out)


def delete_keys_outside(obj, first, last):
    """Delete the keys before `first` and after `last` in every F-curve of the object's action."""
    for fc in compat.action_fcurves(obj):
        points = fc.keyframe_points
        # backwards, so the indices of the points still to visit do not shift
        for i in range(len(points) - 1, -1, -1):
            if not first <= points[i].co[0] <= last:
                points.remove(points[i], fast=True)
        fc.update()


def assign_copy(obj, action):
    """Assign a copy of `action` to obj (5.0 picks the copied slot by its identifier)."""
    work = action.copy()
    obj.animation_data.action = work
    if not compat.action_fcurves(obj):
        raise RuntimeError(f"the copy of {action.name} has no F-curves for {obj.name}")
    return work


def apply_method(obj, method, observed=None):
    """Continue the truncated action with `method` (observed: Extend Motion's most model frames to
    observe, None for its default); PVREDError when Extend Motion refuses."""
    frames = int(round(CONTINUATION_S * scene_fps()))
    if method == "default call":
        api.extend_motion(obj, frames, observed=observed)
    elif method == PLAIN:
        api.extend_motion(obj, frames, observed=observed, self_check=False)
    elif method.endswith(AUTOMATIC):
        model = method[:-len(AUTOMATIC)]
        api.extend_motion(obj, frames, model="cmu" if model == "CMU model" else model, observed=observed)
    elif method == "CMU model, hand mapping":
        api.extend_motion(obj, frames, model="cmu", mapping=CC_BASE_TO_CMU, observed=observed)
    elif method == "Human3.6M model, hand mapping":
        api.extend_motion(obj, frames, model="h36m", mapping=CC_BASE_TO_H36M, observed=observed)
    elif method == LINEAR:
        for fc in compat.action_fcurves(obj):
            fc.extrapolation = "LINEAR"
    elif method != ZERO_VELOCITY:
        raise ValueError(method)


def restore(obj, action, rotation_modes):
    """The original action back, and the rotation modes Extend Motion turned to quaternions."""
    obj.animation_data.action = action
    for pb in obj.pose.bones:
        pb.rotation_mode = rotation_modes[pb.name]


def evaluate_window(obj, first, k, offsets, observed=None, clip_seconds=None):
    """{method: per-horizon error in metres (a list), or the refusal message (a str)}. clip_seconds:
    the truncated action also loses its keys more than that long before k (a short clip)."""
    original = obj.animation_data.action
    rotation_modes = {pb.name: pb.rotation_mode for pb in obj.pose.bones}
    frames = [k + o for o in offsets]
    truth = relative_positions(obj, frames)
    truncated = assign_copy(obj, original)
    start = first if clip_seconds is None else max(first, k - int(round(clip_seconds * scene_fps())))
    delete_keys_outside(obj, start, k)
    results = {}
    for method in METHODS:
        work = assign_copy(obj, truncated)
        try:
            apply_method(obj, method, observed)
            predicted = relative_positions(obj, frames)
            results[method] = np.linalg.norm(predicted - truth, axis=-1).mean(axis=1).tolist()
        except PVREDError as err:
            results[method] = str(err)
        finally:
            restore(obj, original, rotation_modes)
            bpy.data.actions.remove(work)
    bpy.data.actions.remove(truncated)
    # a method that left state behind (a rotation mode, an action) would spoil the next window
    if not np.allclose(relative_positions(obj, frames[-1:]), truth[-1:], atol=1e-5):
        raise RuntimeError(f"{obj.name}: the scene was not restored after frame {k}")
    return results


def evaluate_file(path, n_windows, observed=None, clip_seconds=None):
    """The file's windows and, per method, its per-window errors and refusals."""
    stem = os.path.splitext(os.path.basename(path))[0]
    obj = import_bvh(path)
    first, ends = window_ends(obj, stem, n_windows)
    offsets = horizon_frames(scene_fps())
    methods = {m: {"errors": [], "refused": []} for m in METHODS}
    for k in ends:
        for method, result in evaluate_window(obj, first, k, offsets, observed, clip_seconds).items():
            methods[method]["refused" if isinstance(result, str) else "errors"].append(result)
    return {"first_frame": first, "fps": scene_fps(), "horizon_frames": offsets, "windows": ends, "methods": methods}


def summarise(files, stems):
    """One table: per method the mean error over all windows of `stems`, or its refusal."""
    rows = {}
    for method in METHODS:
        errors = [e for s in stems for e in files[s]["methods"][method]["errors"]]
        refused = [r for s in stems for r in files[s]["methods"][method]["refused"]]
        mean = np.mean(errors, axis=0) if errors else None
        rows[method] = {"errors": None if mean is None else dict(zip(map(str, HORIZONS_MS), mean.tolist())),
                        "windows": len(errors), "refused_windows": len(refused),
                        "refused": refused[0] if refused else None}
    zero = rows[ZERO_VELOCITY]["errors"]
    for row in rows.values():
        ok = row["errors"] is not None and zero is not None
        row["vs_zero_velocity"] = row["errors"][str(RATIO_MS)] / zero[str(RATIO_MS)] if ok else None
    return {"files": list(stems), "windows": sum(len(files[s]["windows"]) for s in stems), "rows": rows}


def run_benchmark(data_dir=None, n_windows=WINDOWS, pattern="*", observed=None, clip_seconds=None):
    """All the numbers, as a dict: per file and per table (locomotion, all)."""
    start = time.perf_counter()
    data_dir = data_dir or default_data_dir()
    paths = sorted(p for p in glob.glob(os.path.join(data_dir, "*.bvh"))
                   if fnmatch.fnmatch(os.path.splitext(os.path.basename(p))[0], pattern))
    if not paths:
        raise SystemExit(f"no .bvh file matching {pattern!r} in {data_dir}")
    files = {os.path.splitext(os.path.basename(p))[0]: evaluate_file(p, n_windows, observed, clip_seconds)
             for p in paths}
    used = [s for s in files if files[s]["windows"]]  # files too short for any window are skipped
    tables = {"locomotion": summarise(files, [s for s in used if s in LOCOMOTION]), "all": summarise(files, used)}
    return {"data": os.path.abspath(data_dir), "blender": bpy.app.version_string, "horizons_ms": list(HORIZONS_MS),
            "skipped": [s for s in files if s not in used], "files": files, "tables": tables,
            "seconds": time.perf_counter() - start}


def format_table(title, table):
    lines = [f"| {title}, {table['windows']} windows (m) | " + " | ".join(map(str, HORIZONS_MS))
             + f" | vs zero-velocity at {RATIO_MS} ms |", "|---" * (len(HORIZONS_MS) + 2) + "|"]
    for method, row in table["rows"].items():
        if row["errors"] is None:
            cells = [f"refused: {row['refused']}"] + [""] * len(HORIZONS_MS)
        else:
            cells = [f"{v:.3f}" for v in row["errors"].values()] + [f"{row['vs_zero_velocity']:.2f}x"]
            if row["refused_windows"]:
                cells[-1] += f" (refused in {row['refused_windows']} windows: {row['refused']})"
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def per_file_lines(files, method="default call"):
    """Per file: `method`'s error / the better floor's (holding, Linear) at each horizon, and
    whether it beats both up to 400 ms and holding at 1000 ms."""
    lines = [f"| file | {method} / the better of holding and Linear at " + " | ".join(map(str, HORIZONS_MS))
             + " | beats both to 400 ms | no worse than holding at 1000 ms |", "|---" * (len(HORIZONS_MS) + 3) + "|"]
    for stem, f in files.items():
        rows = {m: np.mean(f["methods"][m]["errors"], axis=0) for m in (method, LINEAR, ZERO_VELOCITY)
                if f["methods"][m]["errors"]}
        if len(rows) < 3:
            continue
        ratio = rows[method] / np.minimum(rows[LINEAR], rows[ZERO_VELOCITY])
        short = [i for i, ms in enumerate(HORIZONS_MS) if ms <= 400]
        motion = "walk" if stem in LOCOMOTION else "other"
        lines.append(f"| {stem} ({motion}) | " + " | ".join(f"{r:.2f}" for r in ratio)
                     + f" | {'yes' if np.all(ratio[short] < 1) else 'no'}"
                     + f" | {'yes' if rows[method][-1] <= rows[ZERO_VELOCITY][-1] else 'no'} |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(prog=".venv-bpy50/bin/python -m bench.external_motion",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--data", default=default_data_dir(), help="folder of the CC_Base .bvh files")
    parser.add_argument("--windows", type=int, default=WINDOWS, help="at most this many windows per file")
    parser.add_argument("--files", default="*", help="file name pattern without .bvh, e.g. 007_04 or '007_*'")
    parser.add_argument("--json", help="write all the numbers to this file")
    parser.add_argument("--observed", type=int, default=None,
                        help="the models observe at most this many model frames (25 fps), e.g. 12 for 0.5 s")
    parser.add_argument("--clip-seconds", type=float, default=None,
                        help="the truncated action keeps only this many seconds before the window end (a short "
                             "clip: nothing older for the model or its self-check), e.g. 0.5")
    parser.add_argument("--per-file", action="store_true",
                        help="also the default call (and each --model row) per file against the floors")
    parser.add_argument("--model", action="append", default=[],
                        help="also a row for this model file with automatic mapping (repeatable)")
    args = parser.parse_args(argv)
    METHODS[-2:-2] = [path + AUTOMATIC for path in args.model]
    result = run_benchmark(args.data, args.windows, args.files, args.observed, args.clip_seconds)
    observed = f", models observe at most {args.observed} model frames" if args.observed else ""
    if args.clip_seconds:
        observed += f", clips of {args.clip_seconds:g} s"
    print(f"\nBlender {result['blender']}, {args.data}, at most {args.windows} windows per file{observed}"
          + (f", skipped (too short): {', '.join(result['skipped'])}" if result["skipped"] else ""))
    for name, title in (("locomotion", "locomotion"), ("all", "all files")):
        if result["tables"][name]["windows"]:
            print(f"\n{format_table(title, result['tables'][name])}")
    if args.per_file:
        for method in ["default call"] + [path + AUTOMATIC for path in args.model]:
            print("\n" + per_file_lines(result["files"], method))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)
    print(f"\n{result['seconds']:.1f} s for {len(result['files'])} files")


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)
