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
  imported rig: a copy of its action with the gap's keys deleted, then Blender's keys as they are
  (Bezier), all keys Linear, and api.fill_gap(obj, first, last) as a user calls it (Auto,
  automatic mapping; method "hermite" too). Positions and rotations of the 22 EVAL_BONES'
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

GAPS_30FPS = (5, 15, 30, 45)
KEYS_EACH_SIDE = 10  # keys left on each side of a gap for Blender's curves (its handles see two)
FPS = 30.0
METHODS = ("Blender Linear", "Blender Bezier", "SLERP", "Hermite", "Fill Gap")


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


def errors(skel, q, p, q_true, p_true, units):
    P, P_true = (skeletons.forward_kinematics(skel, rotations.quat_to_expmap(a), b) for a, b in
                 ((q, p), (q_true, p_true)))
    l2p = np.linalg.norm(P - P_true, axis=-1).mean() * units
    return l2p, quaternion_distance(global_rotations(skel, q), global_rotations(skel, q_true))


def quaternion_distance(q, q_true):
    q = np.where(np.sum(q * q_true, axis=-1, keepdims=True) < 0, -q, q)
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
                s = np.arange(1, span) / span
                keys = np.r_[first - KEYS_EACH_SIDE + 1:first + 1, last:last + KEYS_EACH_SIDE]
                values = np.concatenate([q[keys].reshape(len(keys), -1), p[keys]], axis=1)
                at = np.arange(first + 1, last, dtype=float)
                for interpolation, method in (("LINEAR", "Blender Linear"), ("BEZIER", "Blender Bezier")):
                    played = curves.play(keys.astype(float), values, at, interpolation)
                    qb = played[:, :4 * skel.n_joints].reshape(len(at), skel.n_joints, 4)
                    qb = qb / np.maximum(np.linalg.norm(qb, axis=-1, keepdims=True), 1e-12)
                    rows[method].append(errors(skel, qb, played[:, 4 * skel.n_joints:], truth_q, truth_p,
                                               skel.units_to_meters))
                rows["SLERP"].append(errors(skel, rotations.slerp(q[first][None], q[last][None], s[:, None]),
                                            p[first] + s[:, None] * (p[last] - p[first]), truth_q, truth_p,
                                            skel.units_to_meters))
                for method, gm in (("Hermite", None), ("Fill Gap", network)):
                    ends = ends_at_rate(q, p, first, last, gm, float(model.meta["fps"]))
                    fq, fp = inbetween.fill(ends, skel, s, gm)
                    rows[method].append(errors(skel, fq, fp, truth_q, truth_p, skel.units_to_meters))
        out[gap] = {m: tuple(np.mean(v, axis=0).tolist()) for m, v in rows.items()}
        counts[gap] = len(rows["SLERP"])
    bpy.data.objects.remove(curves.obj)
    return out, counts, network.name if network is not None else None


def ends_at_rate(q, p, first, last, gap_model, model_fps):
    """GapEnds read from the 30 fps frames at the in-between model's rate (fill_call.read's times)."""
    rate = gap_model.fps if gap_model is not None else model_fps
    context = gap_model.context if gap_model is not None else 2
    step = FPS / rate
    t = np.concatenate([first - step * np.arange(context - 1, -1, -1), last + step * np.arange(context)])
    src = np.arange(len(q), dtype=float)
    qq, pp = timing.resample_quaternions(src, q, t), timing.resample_linear(src, p, t)
    return inbetween.GapEnds(qq[:context], pp[:context], qq[context:], pp[context:], (last - first) / step, rate)


def cc_base_fills(n_windows, files=None):
    """{gap: {method: (L2P, L2Q)}}, window counts: the real calls on the CC_Base rig."""
    paths = sorted(glob.glob(os.path.join(ext.default_data_dir(), "*.bvh")))
    rows = {g: {m: [] for m in ("Blender Linear", "Blender Bezier", "Hermite", "Fill Gap")} for g in GAPS_30FPS}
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
                at = list(range(first + 1, last, stride))
                truth = bone_states(obj, at)
                cut = ext.assign_copy(obj, original)
                delete_keys_inside(obj, first, last)
                for method in rows[gap]:
                    ext.assign_copy(obj, cut)
                    if method == "Blender Linear":
                        for fc in compat.action_fcurves(obj):
                            for kp in fc.keyframe_points:
                                kp.interpolation = "LINEAR"
                    elif method == "Hermite":
                        api.fill_gap(obj, first, last, method="hermite")
                    elif method == "Fill Gap":
                        api.fill_gap(obj, first, last)
                    rows[gap][method].append(state_errors(bone_states(obj, at), truth))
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


def state_errors(a, b):
    return float(np.linalg.norm(a[0] - b[0], axis=-1).mean()), quaternion_distance(a[1], b[1])


def table(title, results, counts):
    lines = [f"{title}", "| gap at 30 fps | windows | " + " | ".join(f"{m} L2P" for m in results[GAPS_30FPS[0]])
             + " | Fill Gap / better Blender | L2Q: " + " | ".join(results[GAPS_30FPS[0]]) + " |"]
    for gap in GAPS_30FPS:
        row = results[gap]
        better = min(row["Blender Linear"][0], row["Blender Bezier"][0])
        l2p = " | ".join(f"{v[0]:.4f}" for v in row.values())
        l2q = " | ".join(f"{v[1]:.4f}" for v in row.values())
        lines.append(f"| {gap} | {counts[gap]} | {l2p} | {row['Fill Gap'][0] / better:.3f} | {l2q} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", nargs="+", default=["s11", "cmu", "cc_base"], choices=["s11", "cmu", "cc_base"])
    ap.add_argument("--windows", type=int, default=4)
    ap.add_argument("--gap-model", help="an in-between model file for the data set sets instead of the bundled one")
    ap.add_argument("--json")
    a = ap.parse_args()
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
