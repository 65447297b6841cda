"""In-betweening (Fill Gap) in numpy: the motion between the end of one stretch of motion and the
start of the next. No bpy; the trainer (model/train_gap.py) and the benchmark use it too.

A fill is a cubic Hermite curve through the gap's two ends with the motion's own slopes there
(each joint quaternion's components and the root's position, as Blender's Bezier keys play
channels), corrected by a small network (an in-between model file): it reads the motion on both
sides and gives each joint a turn, and the root a shift, on basis functions that vanish with
their slopes at both ends (basis). Whatever the network says, the fill meets the motion at both
ends in pose and velocity. Without a network the Hermite curve is the fill.

Conventions: joint quaternions (frames, J, 4) as the extension reads them (joint 0 the root's
world orientation, the others local); root positions (frames, 3) in the skeleton's axes and
units. The network works in the gap's own frame (canonical): the world turned about the up axis so
the body faces the same way at the gap's start, the root's position there at the origin, metres.
"""
import dataclasses
import os

import numpy as np

from . import modelfile, rootmotion, rotations
from .errors import PVREDError
from .skeletons import Skeleton

FORMAT = "pvred_blender.gap_model"
# A joint's slope at a gap's end is its own for gaps up to this long; over longer gaps it leans
# towards the chord (the straight line from end to end) as 1 / length: the motion's velocity at
# an end says less about the middle of a long gap (chosen on the training data,
# docs/benchmarks/fill_gap.md). The root's travel keeps its own slopes.
TANGENT_REACH_SECONDS = 0.7
FORMAT_VERSION = 1
MAX_LAYERS = 8


def basis(s, n_basis):
    """(len(s), n_basis): 16 s^2 (1 - s)^2 P_k(2s - 1) for the Legendre polynomials P_0..P_{n-1}:
    each is zero with its slope at s = 0 and s = 1, so a correction made of them keeps both seams."""
    s = np.asarray(s, dtype=np.float64)
    x = 2.0 * s - 1.0
    P = [np.ones_like(x), x]
    for k in range(1, n_basis - 1):
        P.append(((2 * k + 1) * x * P[k] - k * P[k - 1]) / (k + 1))
    return 16.0 * ((s * (1.0 - s)) ** 2)[:, None] * np.stack(P[:n_basis], axis=-1)


def hermite(a, slope_a, b, slope_b, s):
    """Values (len(s), ...) on the cubic Hermite curve from a (s = 0) to b (s = 1), with the slopes
    slope_a and slope_b per unit of s."""
    s = np.asarray(s, dtype=np.float64).reshape((-1,) + (1,) * np.ndim(a))
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * a + (s3 - 2 * s2 + s) * slope_a + (-2 * s3 + 3 * s2) * b
            + (s3 - s2) * slope_b)


@dataclasses.dataclass
class GapEnds:
    """The motion on both sides of a gap, at the in-between model's frame rate.

    before_q (C, J, 4), before_p (C, 3): the C frames up to and including the gap's first frame;
    after_q, after_p: the C frames from the gap's last frame on (the first is the last frame);
    span: the gap's length from first to last frame, in those frames (a fraction allowed);
    fps: their frame rate."""
    before_q: np.ndarray
    before_p: np.ndarray
    after_q: np.ndarray
    after_p: np.ndarray
    span: float
    fps: float


def hermite_fill(ends, s):
    """The Hermite part of a fill at gap positions s (0 = the first frame, 1 = the last):
    (joint quaternions (n, J, 4), root positions (n, 3)). Slopes: the last step before the gap and
    the first after it, leaning towards the chord on long gaps (TANGENT_REACH_SECONDS)."""
    a = ends.before_q[-1]
    before = rotations.quat_continuity(rotations.in_hemisphere_of(ends.before_q, a)[::-1], axis=0)[::-1]
    after = rotations.quat_continuity(rotations.in_hemisphere_of(ends.after_q, a), axis=0)
    span = float(ends.span)
    own = min(1.0, TANGENT_REACH_SECONDS * float(ends.fps) / span)
    chord = after[0] - before[-1]
    q = hermite(a, own * (before[-1] - before[-2]) * span + (1 - own) * chord, after[0],
                own * (after[1] - after[0]) * span + (1 - own) * chord, s)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    p = hermite(ends.before_p[-1], (ends.before_p[-1] - ends.before_p[-2]) * span, ends.after_p[0],
                (ends.after_p[1] - ends.after_p[0]) * span, s)
    return q, p


def canonical_turn(root_quaternion):
    """The turn T (3, 3) about the up axis that makes the body at the gap's start face heading 0:
    a world row vector v is v @ T in the gap's frame, an orientation G (rootmotion's) is G @ T."""
    return rootmotion.yaw_matrix(rootmotion.heading(rotations.quat_to_rotmat(root_quaternion)))


def _in_gap_frame(q, T):
    """Joint quaternions (n, J, 4) with the root's (joint 0) orientation in the gap's frame."""
    out = np.array(q, dtype=np.float64, copy=True)
    out[:, 0] = rotations.rotmat_to_quat(rotations.quat_to_rotmat(out[:, 0]) @ T)
    return out


def _in_world(q, T):
    """_in_gap_frame's inverse."""
    out = np.array(q, dtype=np.float64, copy=True)
    out[:, 0] = rotations.rotmat_to_quat(rotations.quat_to_rotmat(out[:, 0]) @ T.T)
    return out


def features(ends, skeleton):
    """The network's input (F,): both sides' joint rotations as exp maps (the root's in the gap's
    frame), the root's positions in the gap's frame (m), and the gap's length (frames, and its log)."""
    T = canonical_turn(ends.before_q[-1, 0])
    origin = ends.before_p[-1]
    parts = []
    for q, p in ((ends.before_q, ends.before_p), (ends.after_q, ends.after_p)):
        e = rotations.quat_to_expmap(_in_gap_frame(q, T))
        parts += [e.reshape(-1), ((p - origin) @ T * skeleton.units_to_meters).reshape(-1)]
    parts.append([float(ends.span), np.log(float(ends.span))])
    return np.concatenate(parts)


def residuals(ends, skeleton, q_true, p_true, s):
    """What the network is trained to give at gap positions s: (n, 3 J + 3), each joint's turn
    from the Hermite fill to the real rotation (exp map; the root's in the gap's frame) and the
    root's shift (m, the gap's frame)."""
    q_h, p_h = hermite_fill(ends, s)
    T = canonical_turn(ends.before_q[-1, 0])
    turn = rotations.quat_to_expmap(rotations.quat_multiply(_in_gap_frame(q_true, T),
                                                             rotations.quat_conjugate(_in_gap_frame(q_h, T))))
    shift = (p_true - p_h) @ T * skeleton.units_to_meters
    return np.concatenate([turn.reshape(len(s), -1), shift], axis=1)


def corrected(ends, skeleton, q_h, p_h, r):
    """The Hermite fill (q_h, p_h) turned and shifted by residuals r (n, 3 J + 3) (residuals' inverse)."""
    n, J = len(r), skeleton.n_joints
    T = canonical_turn(ends.before_q[-1, 0])
    turn = rotations.expmap_to_quat(r[:, :3 * J].reshape(n, J, 3))
    q = _in_world(rotations.quat_multiply(turn, _in_gap_frame(q_h, T)), T)
    p = p_h + r[:, 3 * J:] @ T.T / skeleton.units_to_meters
    return q, p


class GapModel:
    """An in-between model file: a multilayer perceptron (ReLU between layers) from features(),
    standardised, to basis coefficients of the residuals, scaled."""

    def __init__(self, meta, weights, path=None):
        self.meta, self.weights, self.path = meta, weights, path
        self.skeleton = Skeleton.from_dict(meta["skeleton"])
        self.n_basis = int(meta["n_basis"])
        self.context = int(meta["context"])
        self.fps = float(meta["fps"])
        w = {k: v.astype(np.float64) for k, v in weights.items()}
        self.layers = [(w[f"layer{i}.weight"], w[f"layer{i}.bias"]) for i in range(int(meta["n_layers"]))]
        self.in_mean, self.in_scale, self.out_scale = w["input_mean"], w["input_scale"], w["output_scale"]
        # gaps shorter than the first (seconds) get none of the network's correction, longer than the
        # second all of it, linearly between: where it was measured worse than the Hermite curve alone
        self.network_seconds = tuple(meta.get("network_seconds", (0.0, 0.0)))

    def weight(self, seconds):
        """How much of the network's correction a gap this long (first to last frame) gets."""
        lo, hi = self.network_seconds
        return 1.0 if seconds >= hi else 0.0 if seconds <= lo else (seconds - lo) / (hi - lo)

    @property
    def name(self):
        return self.meta.get("name") or os.path.splitext(os.path.basename(self.path or "gap"))[0]

    def coefficients(self, x):
        """(..., n_basis, 3 J + 3) basis coefficients for features x (..., F)."""
        h = (np.asarray(x, dtype=np.float64) - self.in_mean) / self.in_scale
        for i, (W, b) in enumerate(self.layers):
            h = h @ W.T + b
            if i < len(self.layers) - 1:
                h = np.maximum(h, 0.0)
        return (h * self.out_scale).reshape(h.shape[:-1] + (self.n_basis, -1))


def fill(ends, skeleton, s, gap_model=None):
    """The fill at gap positions s (0 < s < 1): (joint quaternions (n, J, 4), root positions (n, 3)),
    each quaternion in the hemisphere of the one at the gap's start."""
    q_h, p_h = hermite_fill(ends, s)
    if gap_model is None:
        return q_h, p_h
    weight = gap_model.weight(float(ends.span) / float(ends.fps))
    if weight == 0.0:
        return q_h, p_h
    coef = gap_model.coefficients(features(ends, skeleton))
    q, p = corrected(ends, skeleton, q_h, p_h, weight * (basis(s, gap_model.n_basis) @ coef))
    return rotations.in_hemisphere_of(q, ends.before_q[-1]), p


def expected_shapes(meta):
    sizes = [int(meta["n_features"])] + [int(h) for h in meta["hidden"]] + \
        [int(meta["n_basis"]) * (3 * Skeleton.from_dict(meta["skeleton"]).n_joints + 3)]
    shapes = {"input_mean": (sizes[0],), "input_scale": (sizes[0],), "output_scale": (sizes[-1],)}
    for i, (n_in, n_out) in enumerate(zip(sizes, sizes[1:])):
        shapes[f"layer{i}.weight"] = (n_out, n_in)
        shapes[f"layer{i}.bias"] = (n_out,)
    return shapes


def n_features(skeleton, context):
    return 2 * context * (3 * skeleton.n_joints + 3) + 2


def _validate(meta, weights, where):
    if meta.get("format") != FORMAT:
        raise PVREDError(f"{where}: not an in-between model file (format {meta.get('format')!r:.60})")
    if meta.get("format_version") != FORMAT_VERSION or isinstance(meta.get("format_version"), bool):
        raise PVREDError(f"{where}: unknown in-between model format version {meta.get('format_version')!r:.20}")
    need = ("skeleton", "fps", "context", "n_basis", "hidden", "n_features", "n_layers")
    missing = [k for k in need if k not in meta]
    if missing:
        raise PVREDError(f"{where}: metadata is missing {', '.join(missing)}")
    ok = (modelfile.is_number(meta["fps"], 1.0, modelfile.MAX_FPS) and modelfile.is_whole(meta["context"], 2, 1000)
          and modelfile.is_whole(meta["n_basis"], 1, 32) and isinstance(meta["hidden"], list)
          and len(meta["hidden"]) < MAX_LAYERS
          and all(modelfile.is_whole(h, 1, modelfile.MAX_HIDDEN) for h in meta["hidden"])
          and meta["n_layers"] == len(meta["hidden"]) + 1)
    seconds = meta.get("network_seconds", [0.0, 0.0])
    ok = ok and isinstance(seconds, list) and len(seconds) == 2 and seconds[0] <= seconds[1] \
        and all(modelfile.is_number(x, 0.0, 60.0) for x in seconds)
    if not ok:
        raise PVREDError(f"{where}: bad in-between settings (fps, context, n_basis, hidden, n_layers, network_seconds)")
    try:
        skel = Skeleton.from_dict(meta["skeleton"])
    except (ValueError, KeyError, TypeError) as err:
        raise PVREDError(f"{where}: bad skeleton ({err})") from None
    if meta["n_features"] != n_features(skel, meta["context"]):
        raise PVREDError(f"{where}: n_features {meta['n_features']!r:.20} does not match its skeleton and context")
    modelfile.check_weights(weights, expected_shapes(meta), where, "an in-between model")
    if not np.all(weights["input_scale"] > 0):
        raise PVREDError(f"{where}: input_scale must be positive")


def _gap_model_of(meta, arrays, path):
    _validate(meta, arrays, path)
    return GapModel(meta, {k: v.astype(np.float32) for k, v in arrays.items()}, path)


def load_gap_model(path):
    """The GapModel at path, validated (no pickle); PVREDError with one line naming the file."""
    return modelfile.load_checked(path, _gap_model_of)


def save_gap_model(path, weights, meta, dtype="float32"):
    """Validate and write atomically."""
    path = os.fspath(path)
    meta = dict(meta, format=FORMAT, format_version=FORMAT_VERSION)
    arrays = {k: np.asarray(v, dtype=dtype) for k, v in weights.items()}
    _validate(meta, arrays, path)
    return modelfile.write_archive(path, meta, arrays)


# the gap lengths (frames at 30 fps) every Fill Gap table reports: the trainer's validation and
# bench/inbetween.py
GAPS_30FPS = (5, 15, 30, 45)
HERMITE_CONTEXT = 2  # frames each side a fill without a network reads (its slopes)


def end_times(first, last, step, context):
    """(the times read before the gap, up to `first`; those from `last` on): `context` of each,
    `step` apart (scene frames per in-between model frame)."""
    return (first - step * np.arange(context - 1, -1, -1, dtype=np.float64),
            last + step * np.arange(context, dtype=np.float64))


def ends_from_frames(skeleton, q, p, first, last, context, fps):
    """GapEnds of a clip at the model's rate: joint quaternions q (T, J, 4) and root positions p
    (T, 3), the gap from frame `first` to frame `last` (whole frames)."""
    return GapEnds(q[first - context + 1:first + 1], p[first - context + 1:first + 1],
                   q[last:last + context], p[last:last + context], float(last - first), float(fps))
