"""Fill Gap against Blender's interpolation of the keys left, in bpy 5.0:
.venv-bpy50/bin/python -m bench.inbetween [--sets s11 cmu cc_base] [--windows 4] [--json OUT]

Gaps of 5, 15, 30 and 45 frames at 30 fps cut out of real motion (the frames strictly between
two keys), filled from the motion outside them only. Errors over the gap's frames, then the mean
over windows:
- L2P: the mean distance of the joints' world positions to the real ones (m, root travel
  included);
- L2Q: the mean over joints of |q - q_true| of their world (global) rotation quaternions, each in
  the real one's hemisphere.
Both are per joint (not LAFAN1's norm of the whole pose vector, nor its normalisation).

Sets, each by itself:
- s11, cmu: Human3.6M's validation subject S11 (25 fps) and the CMU validation files (60 fps),
  resampled to 30 fps (quaternion nlerp, positions linear), as the data sets' skeletons. Per
  sequence `--windows` gap starts drawn with RandomState(bench.common.SEED). Blender's Linear and
  Bezier: each quaternion component and the root position as F-curves keyed at every 30 fps frame
  outside the gap, evaluated by Blender (auto-clamped handles, as keys get them); SLERP: each
  joint slerped from the gap's first key to its last, the root's position linear. Hermite and
  network: core/inbetween.fill, what fill_gap computes (method "hermite", and the bundled
  in-between network of the skeleton where there is one), from the motion read at its rate.
- cc_base: the external CC_Base files (evaluation only; bench/external_motion.py's import, 60 fps
  scene, so each gap is twice as many frames), `--windows` per file; the real calls on the
  imported rig: a copy of its action with the gap's keys deleted, then all keys Linear, all keys
  Bezier with auto-clamped handles (the importer keys Linear), and api.fill_gap(obj, first, last)
  as a user calls it (Auto, automatic mapping; method "hermite" too). Positions and rotations of the 22 EVAL_BONES'
  heads and world matrices, every frame of the gap (every third for gaps over 60 frames).
"""
import argparse
import glob
import json
import os
import time
import warnings

import bpy
import numpy as np

from bench import external_motion as ext
from bench.common import SEED, data_dir
from model import data
from pvred_blender import api, compat, registry
from pvred_blender.core import inbetween, planning, rotations, skeletons, timing

GAPS_30FPS = inbetween.GAPS_30FPS
KEYS_EACH_SIDE = 10  # keys left on each side of a gap for Blender's curves (its handles see two)
FPS = 30.0
METHODS = ("Real motion", "Blender Linear", "Blender Bezier", "SLERP", "Hermite", "Fill Gap")


def resampled(skel, frames, fps):
    """(joint quaternions (T, J, 4), root positions (T, 3)) at 30 fps."""
    w = planning.window_from_clip(skel, frames, fps)
    q = rotations.quat_continuity(rotations.expmap_to_quat(w.joint_expmaps), axis=0)
    src = np.arange(len(frames)) / fps
    dst = np.arange(0.0, src[-1] + 1e-9, 1.0 / FPS)
    return timing.resample_quaternions(src, q, dst), timing.resample_linear(src, w.root_positions, dst)


def global_rotations(skel, q):
    """World rotation quaternions (n, J, 4) of the joints (dataset convention, joint 0 absolute)."""
    R = rotations.quat_to_rotmat(q)
    G = np.empty_like(R)
    for j, p in enumerate(skel.parents):
        G[:, j] = R[:, j] if p < 0 else R[:, j] @ G[:, p]
    return rotations.rotmat_to_quat(G)


def errors(skel, q, p, q_true, p_true, units, ends):
    """(L2P, L2Q, foot slide) of a fill; ends: the world joint positions at the gap's two keys."""
    P, P_true = (skeletons.forward_kinematics(skel, rotations.quat_to_expmap(a), b) for a, b in
                 ((q, p), (q_true, p_true)))
    l2p = np.linalg.norm(P - P_true, axis=-1).mean() * units
    toes = [skel.joint_names.index(n) for n in TOES[skel.name]]
    slide = foot_slide(np.concatenate([ends[:1], P, ends[1:]])[:, toes] * units, 1, FPS)
    return l2p, quaternion_distance(global_rotations(skel, q), global_rotations(skel, q_true)), slide


# Foot slide: the toes' mean speed along the ground (cm/s) on the frames (from the gap's first key
# to its last) where they are within FOOT_DOWN of their lowest height there: how far the feet
# skate where they should stand. The real motion's own is the reference (mocap feet roll a little).
TOES = {"cmu": ("ltoes", "rtoes"), "h36m": ("LeftToeBase", "RightToeBase")}
FOOT_DOWN = 0.02


def foot_slide(toes, up, fps):
    """toes: (n, 2, 3) world positions (m), `fps` frames a second; up: the index of the up axis."""
    ground = [k for k in range(3) if k != up]
    speed = np.linalg.norm(np.diff(toes[..., ground], axis=0), axis=-1) * fps * 100
    down = toes[1:, :, up] < toes[:, :, up].min(axis=0) + FOOT_DOWN
    return float((speed * down).sum() / max(down.sum(), 1))


def quaternion_distance(q, q_true):
    q = rotations.in_hemisphere_of(q, q_true)
    return float(np.linalg.norm(q - q_true, axis=-1).mean())


class BlenderCurves:
    """F-curves on one scratch object, keyed and evaluated by Blender: its Linear and Bezier
    interpolation of a gap's keys left."""

    def __init__(self, n_channels):
        self.obj = bpy.data.objects.new("pvred_bench_curves", None)
        bpy.context.scene.collection.objects.link(self.obj)
        compat.ensure_action(self.obj, "pvred_bench_curves")
        self.curves = [compat.new_fcurve(self.obj, f'["c{k}"]', 0, "bench") for k in range(n_channels)]
        self.n_keys = None

    def play(self, frames, values, at, interpolation):
        """values (K, C) keyed at frames (K,) -> Blender's curves at `at` (n, C)."""
        co = np.empty((len(frames), 2), dtype=np.float32)
        co[:, 0] = frames
        for k, fc in enumerate(self.curves):
            kp = fc.keyframe_points
            if len(kp) != len(frames):
                while len(kp):
                    kp.remove(kp[0], fast=True)
                kp.add(len(frames))
            co[:, 1] = values[:, k]
            kp.foreach_set("co", co.ravel())
            kind = np.full(len(frames), bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items[
                interpolation].value, dtype=np.int32)
            kp.foreach_set("interpolation", kind)
            for h in ("handle_left_type", "handle_right_type"):
                kp.foreach_set(h, np.full(len(frames), bpy.types.Keyframe.bl_rna.properties[h].enum_items[
                    "AUTO_CLAMPED"].value, dtype=np.int32))
            fc.update()
        return np.array([[fc.evaluate(t) for fc in self.curves] for t in at])


def dataset_windows(name, n_windows):
    """(skeleton, [(q, p) of each sequence at 30 fps])."""
    if name == "s11":
        skel, seqs, fps = skeletons.H36M, data.load_h36m(data_dir(), [data.H36M_VALIDATION_SUBJECT]), data.FPS["h36m"]
    else:
        skel, seqs, fps = skeletons.CMU, data.load_cmu(data_dir(), "validation"), data.FPS["cmu"]
    return skel, [resampled(skel, s.frames, fps) for s in seqs]


def dataset_fills(name, n_windows, gap_model=None):
    """{gap: {method: (L2P, L2Q)}} and the window count per gap."""
    skel, clips = dataset_windows(name, n_windows)
    model = registry.get_model("h36m" if name == "s11" else "cmu")
    network = gap_model or registry.gap_model_for(model)
    curves = BlenderCurves(4 * skel.n_joints + 3)
    out, counts = {}, {}
    for gap in GAPS_30FPS:
        span = gap + 1
        rows = {m: [] for m in METHODS}
        for q, p in clips:
            rng = np.random.RandomState(SEED)
            context = KEYS_EACH_SIDE + 12
            lo, hi = context, len(q) - span - context
            if hi <= lo:
                continue
            for first in rng.randint(lo, hi, size=n_windows):
                last = first + span
                truth_q, truth_p = q[first + 1:last], p[first + 1:last]
                keyed = [first, last]
                at_keys = skeletons.forward_kinematics(skel, rotations.quat_to_expmap(q[keyed]), p[keyed])
                rows["Real motion"].append(errors(skel, truth_q, truth_p, truth_q, truth_p, skel.units_to_meters,
                                                  at_keys))
                s = np.arange(1, span) / span
                keys = np.r_[first - KEYS_EACH_SIDE + 1:first + 1, last:last + KEYS_EACH_SIDE]
                values = np.concatenate([q[keys].reshape(len(keys), -1), p[keys]], axis=1)
                at = np.arange(first + 1, last, dtype=float)
                for interpolation, method in (("LINEAR", "Blender Linear"), ("BEZIER", "Blender Bezier")):
                    played = curves.play(keys.astype(float), values, at, interpolation)
                    qb = played[:, :4 * skel.n_joints].reshape(len(at), skel.n_joints, 4)
                    qb = qb / np.maximum(np.linalg.norm(qb, axis=-1, keepdims=True), 1e-12)
                    rows[method].append(errors(skel, qb, played[:, 4 * skel.n_joints:], truth_q, truth_p,
                                               skel.units_to_meters, at_keys))
                rows["SLERP"].append(errors(skel, rotations.slerp(q[first][None], q[last][None], s[:, None]),
                                            p[first] + s[:, None] * (p[last] - p[first]), truth_q, truth_p,
                                            skel.units_to_meters, at_keys))
                for method, gm in (("Hermite", None), ("Fill Gap", network)):
                    ends = ends_at_rate(q, p, first, last, gm, float(model.meta["fps"]))
                    fq, fp = inbetween.fill(ends, skel, s, gm)
                    rows[method].append(errors(skel, fq, fp, truth_q, truth_p, skel.units_to_meters, at_keys))
        out[gap] = {m: tuple(np.mean(v, axis=0).tolist()) for m, v in rows.items()}
        counts[gap] = len(rows["SLERP"])
    bpy.data.objects.remove(curves.obj)
    return out, counts, network.name if network is not None else None


def ends_at_rate(q, p, first, last, gap_model, model_fps):
    """GapEnds read from the 30 fps frames at the in-between model's rate (fill_call.read's times)."""
    rate = gap_model.fps if gap_model is not None else model_fps
    context = gap_model.context if gap_model is not None else inbetween.HERMITE_CONTEXT
    step = FPS / rate
    t = np.concatenate(inbetween.end_times(first, last, step, context))
    src = np.arange(len(q), dtype=float)
    qq, pp = timing.resample_quaternions(src, q, t), timing.resample_linear(src, p, t)
    return inbetween.GapEnds(qq[:context], pp[:context], qq[context:], pp[context:], (last - first) / step, rate)


def cc_base_fills(n_windows, files=None):
    """{gap: {method: (L2P, L2Q)}}, window counts: the real calls on the CC_Base rig."""
    paths = sorted(glob.glob(os.path.join(ext.default_data_dir(), "*.bvh")))
    rows = {g: {m: [] for m in ("Real motion", "Blender Linear", "Blender Bezier", "Hermite", "Fill Gap")}
            for g in GAPS_30FPS}
    for path in paths:
        stem = os.path.basename(path)[:3 + 1 + 2]
        obj = ext.import_bvh(path)
        fps = ext.scene_fps()
        original = obj.animation_data.action
        modes = {pb.name: pb.rotation_mode for pb in obj.pose.bones}
        first_frame, last_frame = (int(round(f)) for f in original.curve_frame_range)
        if stem >= ext.FIRST_T_POSE_FILE:
            first_frame += 1
        for gap in GAPS_30FPS:
            span = int(round((gap + 1) * fps / FPS))
            lo, hi = first_frame + 2, last_frame - span - 2
            if hi <= lo:
                continue
            stride = 3 if span > 61 else 1
            for first in np.random.RandomState(SEED).randint(lo, hi, size=n_windows):
                first, last = int(first), int(first) + span
                at = [first] + list(range(first + 1, last, stride)) + [last]  # with the keys, for the slide
                truth = bone_states(obj, at)
                rows[gap]["Real motion"].append(state_errors(truth, truth, fps / stride))
                cut = ext.assign_copy(obj, original)
                delete_keys_inside(obj, first, last)
                for method in list(rows[gap])[1:]:
                    ext.assign_copy(obj, cut)
                    if method in ("Blender Linear", "Blender Bezier"):
                        for fc in compat.action_fcurves(obj):
                            for kp in fc.keyframe_points:
                                kp.interpolation = "LINEAR" if method == "Blender Linear" else "BEZIER"
                                kp.handle_left_type = kp.handle_right_type = "AUTO_CLAMPED"
                            fc.update()
                    elif method == "Hermite":
                        api.fill_gap(obj, first, last, method="hermite")
                    elif method == "Fill Gap":
                        api.fill_gap(obj, first, last)
                    rows[gap][method].append(state_errors(bone_states(obj, at), truth, fps / stride))
                ext.restore(obj, original, modes)
    out = {g: {m: tuple(np.mean(v, axis=0).tolist()) for m, v in r.items() if v} for g, r in rows.items()}
    return out, {g: len(r["Hermite"]) for g, r in rows.items()}


def delete_keys_inside(obj, first, last):
    for fc in compat.action_fcurves(obj):
        kp = fc.keyframe_points
        for i in range(len(kp) - 1, -1, -1):
            if first < kp[i].co[0] < last:
                kp.remove(kp[i], fast=True)
        fc.update()


def bone_states(obj, frames):
    """(world heads (n, B, 3) in metres, world rotations (n, B, 4)) of the EVAL_BONES."""
    scene = bpy.context.scene
    heads, quats = [], []
    for f in frames:
        scene.frame_set(f)
        m = [obj.matrix_world @ obj.pose.bones[n].matrix for n in ext.EVAL_BONES]
        heads.append([tuple(x.translation) for x in m])
        quats.append([tuple(x.to_quaternion()) for x in m])
    return np.array(heads) * ext.METRES_PER_UNIT, np.array(quats)


def state_errors(a, b, rate):
    """(L2P, L2Q, foot slide) of bone_states a (sampled `rate` times a second) against the real b,
    over the gap's inner frames."""
    toes = [ext.EVAL_BONES.index(f"CC_Base_{s}_ToeBase") for s in "LR"]
    slide = foot_slide(a[0][:, toes], 2, rate)
    return (float(np.linalg.norm(a[0][1:-1] - b[0][1:-1], axis=-1).mean()),
            quaternion_distance(a[1][1:-1], b[1][1:-1]), slide)


def table(title, results, counts):
    """Three tables: L2P (with Fill Gap over the better of Blender's), L2Q, foot slide."""
    methods = [m for m in results[GAPS_30FPS[0]] if m != "Real motion"]
    lines = [title, "| gap at 30 fps | windows | " + " | ".join(f"{m} L2P" for m in methods)
             + " | Fill Gap / better Blender |", "|---" * (len(methods) + 3) + "|"]
    for gap in GAPS_30FPS:
        row = results[gap]
        better = min(row["Blender Linear"][0], row["Blender Bezier"][0])
        lines.append(f"| {gap} | {counts[gap]} | " + " | ".join(f"{row[m][0]:.4f}" for m in methods)
                     + f" | {row['Fill Gap'][0] / better:.3f} |")
    for k, what in ((1, "L2Q"), (2, "foot slide, cm/s")):
        shown = methods if k == 1 else list(results[GAPS_30FPS[0]])
        lines += ["", f"| {what}: gap | " + " | ".join(shown) + " |", "|---" * (len(shown) + 1) + "|"]
        lines += [f"| {gap} | " + " | ".join(f"{results[gap][m][k]:.{4 if k == 1 else 2}f}" for m in shown) + " |"
                  for gap in GAPS_30FPS]
    return "\n".join(lines)


def figure_clips(gap=30, around=6):
    """The README's picture: the CMU validation walk with a `gap`-frame gap at 30 fps, as dataset
    clips (frames `around` before the gap to `around` after) of the real motion, Blender's Bezier
    curves through the keys left and Fill Gap's fill: {name: (T, columns)}."""
    skel = skeletons.CMU
    seq = next(s for s in data.load_cmu(data_dir(), "validation") if s.action == "walking")
    q, p = resampled(skel, seq.frames, data.FPS["cmu"])
    first = len(q) // 2
    last = first + gap + 1
    s = np.arange(1, gap + 1) / (gap + 1)
    keys = np.r_[first - KEYS_EACH_SIDE + 1:first + 1, last:last + KEYS_EACH_SIDE]
    curves = BlenderCurves(4 * skel.n_joints + 3)
    played = curves.play(keys.astype(float), np.concatenate([q[keys].reshape(len(keys), -1), p[keys]], axis=1),
                         np.arange(first + 1, last, dtype=float), "BEZIER")
    bezier = played[:, :4 * skel.n_joints].reshape(gap, skel.n_joints, 4)
    model = registry.get_model("cmu")
    network = registry.gap_model_for(model)
    fq, fp = inbetween.fill(ends_at_rate(q, p, first, last, network, float(model.meta["fps"])), skel, s, network)
    out = {}
    for name, inside in (("Real motion", q[first + 1:last]), ("Blender Bezier", bezier), ("Fill Gap", fq)):
        qq = np.concatenate([q[first - around:first + 1], inside / np.linalg.norm(inside, axis=-1, keepdims=True),
                             q[last:last + around + 1]])
        clip = np.zeros((len(qq), skel.n_columns))
        clip[:, 3:] = rotations.quat_to_expmap(qq).reshape(len(qq), -1)
        out[name] = clip
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", nargs="+", default=["s11", "cmu", "cc_base"], choices=["s11", "cmu", "cc_base"])
    ap.add_argument("--windows", type=int, default=4)
    ap.add_argument("--gap-model", help="an in-between model file for the data set sets instead of the bundled one")
    ap.add_argument("--json")
    ap.add_argument("--figure", help="write the README picture's clips (figure_clips) to this .npz instead")
    a = ap.parse_args()
    if a.figure:
        from pvred_blender.core.atomic import atomic_path
        with atomic_path(a.figure, suffix=".tmp.npz") as temporary:
            np.savez(temporary, **{k.replace(" ", "_"): v for k, v in figure_clips().items()})
        return
    warnings.simplefilter("ignore", UserWarning)  # the data loaders' notes on missing files
    gm = inbetween.load_gap_model(a.gap_model) if a.gap_model else None
    report = {}
    for name in a.sets:
        start = time.time()
        if name == "cc_base":
            results, counts = cc_base_fills(a.windows)
            label = "the bundled networks through Auto"
        else:
            results, counts, label = dataset_fills(name, a.windows, gm)
        report[name] = {str(g): r for g, r in results.items()}
        print(table(f"{name} (Fill Gap: {label or 'Hermite only'}; {time.time() - start:.0f} s)", results, counts))
        print(flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(report, f, indent=1)


if __name__ == "__main__":
    main()
