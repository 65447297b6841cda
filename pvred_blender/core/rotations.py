"""Rotation formulas in numpy: exponential map, quaternion, rotation matrix, Euler angles.

Conventions used everywhere in the project:
- exponential map e (3,): rotation by angle |e| about axis e/|e|;
- quaternion q = (w, x, y, z), unit length, Hamilton product;
- rotation matrix R acts on column vectors (v' = R v) and equals Rodrigues' formula
  R = I + sin(t) K + (1 - cos(t)) K^2 of the exponential map.
All functions accept arrays with any leading shape (..., 3), (..., 4) or (..., 3, 3).
This module is the single numpy definition of each formula; the trainer's torch versions are in
model/rotations_torch.py and are tested against these.
"""
import numpy as np

__all__ = [
    "expmap_to_quat", "quat_to_expmap", "quat_to_rotmat", "rotmat_to_quat",
    "expmap_to_rotmat", "rotmat_to_expmap", "quat_multiply", "quat_conjugate",
    "quat_continuity", "rotmat_to_euler_srnn", "quat_to_euler_zyx",
    "expmap_to_euler_srnn", "expmap_to_euler_zyx",
]


def _half_sinc(angle):
    """sin(angle/2) / angle, finite at 0 (limit 1/2). np.sinc(x) = sin(pi x) / (pi x)."""
    return 0.5 * np.sinc(angle / (2.0 * np.pi))


def expmap_to_quat(e):
    """Eq. 10 of the paper: q = (cos(|e|/2), sin(|e|/2)/|e| * e)."""
    e = np.asarray(e, dtype=np.float64)
    angle = np.linalg.norm(e, axis=-1, keepdims=True)
    return np.concatenate([np.cos(0.5 * angle), _half_sinc(angle) * e], axis=-1)


def quat_to_expmap(q):
    """Inverse of expmap_to_quat, picking the hemisphere w >= 0 so that |e| <= pi."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    q = np.where(q[..., :1] < 0.0, -q, q)
    w, v = q[..., :1], q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, w)
    # angle / s -> 2 / w as s -> 0 (w -> 1 there because w >= 0).
    small = s < 1e-8
    scale = np.where(small, 2.0 / np.maximum(w, 1e-12), angle / np.where(small, 1.0, s))
    return scale * v


def quat_multiply(a, b):
    """Hamilton product a * b (apply b first, then a)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))  # views and one array: called often on small arrays
    out[..., 0] = aw * bw - ax * bx - ay * by - az * bz
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def quat_conjugate(q):
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_power(q, t):
    """q^t for unit quaternions (..., 4) and exponents t broadcasting against q[..., 0]: the turn
    about the same axis by t times the angle (|angle| <= pi)."""
    return expmap_to_quat(quat_to_expmap(q) * np.asarray(t, dtype=np.float64)[..., None])


def keep_turning(previous, last, n):
    """Rotations (..., n, J, 4) for frames 1..n after `last` that keep the angular velocity of the
    last two frames: (last previous^-1)^t last. previous, last: (..., J, 4). With keep_turning_at
    the one definition of the constant-velocity continuation (the seam blend and the self-check)."""
    return keep_turning_at(previous, last, np.arange(1, int(n) + 1, dtype=np.float64))


def keep_turning_at(previous, last, t):
    """keep_turning at times t (n,) after `last`, in steps of the previous -> last interval
    (fractions too): (..., n, J, 4)."""
    step = quat_multiply(last, quat_conjugate(previous))
    t = np.asarray(t, dtype=np.float64)[:, None]  # (n, 1): against the joints
    return quat_multiply(quat_power(step[..., None, :, :], t), last[..., None, :, :])


def slerp(a, b, w):
    """Rotations (..., 4) from a (w = 0) to b (w = 1) along the shorter arc."""
    return quat_multiply(a, quat_power(quat_multiply(quat_conjugate(a), b), w))


def in_hemisphere_of(q, reference):
    """q (..., 4) with each quaternion's sign flipped where it points away from `reference`
    (broadcasting): the same rotations, components that interpolate towards the reference's."""
    q = np.asarray(q, dtype=np.float64)
    return np.where(np.sum(q * reference, axis=-1, keepdims=True) < 0.0, -q, q)


def nlerp(a, b, w):
    """Rotations (..., 4) between a (w = 0) and b (w = 1): the normalised weighted sum, b first
    put in a's hemisphere. Close to slerp for close rotations (neighbouring frames), and a
    component that is zero in both stays exactly zero (a hinge's other axes)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    w = np.asarray(w, dtype=np.float64)[..., None]
    b = in_hemisphere_of(b, a)
    mixed = (1.0 - w) * a + w * b
    return mixed / np.linalg.norm(mixed, axis=-1, keepdims=True)


def quat_to_rotmat(q):
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def rotmat_to_quat(R):
    """Shepperd's method: use the largest of w, x, y, z as pivot for stability. Returns w >= 0."""
    R = np.asarray(R, dtype=np.float64)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    trace = m00 + m11 + m22
    candidates = np.stack([trace, m00, m11, m22], axis=-1)
    pivot = np.argmax(candidates, axis=-1)
    out = np.empty(R.shape[:-2] + (4,))

    def r(i, j):
        return R[..., i, j]
    # One formula per pivot, all evaluated, then selected (vectorised; the unused ones may be NaN).
    with np.errstate(invalid="ignore", divide="ignore"):
        s0 = np.sqrt(np.maximum(1.0 + trace, 0.0)) * 2
        q0 = np.stack([0.25 * s0, (r(2, 1) - r(1, 2)) / s0, (r(0, 2) - r(2, 0)) / s0, (r(1, 0) - r(0, 1)) / s0], -1)
        s1 = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 0.0)) * 2
        q1 = np.stack([(r(2, 1) - r(1, 2)) / s1, 0.25 * s1, (r(0, 1) + r(1, 0)) / s1, (r(0, 2) + r(2, 0)) / s1], -1)
        s2 = np.sqrt(np.maximum(1.0 + m11 - m00 - m22, 0.0)) * 2
        q2 = np.stack([(r(0, 2) - r(2, 0)) / s2, (r(0, 1) + r(1, 0)) / s2, 0.25 * s2, (r(1, 2) + r(2, 1)) / s2], -1)
        s3 = np.sqrt(np.maximum(1.0 + m22 - m00 - m11, 0.0)) * 2
        q3 = np.stack([(r(1, 0) - r(0, 1)) / s3, (r(0, 2) + r(2, 0)) / s3, (r(1, 2) + r(2, 1)) / s3, 0.25 * s3], -1)
    for k, qk in enumerate((q0, q1, q2, q3)):
        sel = pivot == k
        out[sel] = qk[sel]
    out = out / np.linalg.norm(out, axis=-1, keepdims=True)
    return np.where(out[..., :1] < 0.0, -out, out)


def expmap_to_rotmat(e):
    """Rodrigues' formula, computed through the quaternion (exact and finite at 0)."""
    return quat_to_rotmat(expmap_to_quat(e))


def rotmat_to_expmap(R):
    return quat_to_expmap(rotmat_to_quat(R))


def quat_continuity(q, axis=0):
    """Flip signs along `axis` so consecutive quaternions lie in the same hemisphere (q ~ -q)."""
    q = np.array(q, dtype=np.float64)
    q = np.moveaxis(q, axis, 0)
    if q.shape[0] > 1:
        dots = np.sum(q[1:] * q[:-1], axis=-1)
        flips = np.cumsum(dots < 0.0, axis=0) % 2  # each negative dot toggles the running sign
        signs = np.concatenate([np.ones((1,) + dots.shape[1:]), 1.0 - 2.0 * flips], axis=0)
        q = q * signs[..., None]
    return np.moveaxis(q, 0, axis)


def rotmat_to_euler_srnn(R):
    """Euler angles of the SRNN / Martinez benchmark (RotMat2Euler), used by the standard error.

    e2 = -asin(R02), e1 = atan2(R12, R22), e3 = atan2(R01, R00); gimbal case R02 = +-1 exactly:
    e3 = 0, e1 = atan2(R01, R02), e2 = +pi/2 if R02 = -1 else -pi/2. Returns (..., 3) = (e1, e2, e3).
    """
    R = np.asarray(R, dtype=np.float64)
    r02 = R[..., 0, 2]
    gimbal = np.abs(r02) == 1.0
    e2 = -np.arcsin(np.clip(r02, -1.0, 1.0))
    e1 = np.arctan2(R[..., 1, 2] / np.cos(np.where(gimbal, 0.0, e2)), R[..., 2, 2] / np.cos(np.where(gimbal, 0.0, e2)))
    e3 = np.arctan2(R[..., 0, 1] / np.cos(np.where(gimbal, 0.0, e2)), R[..., 0, 0] / np.cos(np.where(gimbal, 0.0, e2)))
    e1 = np.where(gimbal, np.arctan2(R[..., 0, 1], R[..., 0, 2]), e1)
    e2 = np.where(gimbal, np.where(r02 == -1.0, np.pi / 2, -np.pi / 2), e2)
    e3 = np.where(gimbal, 0.0, e3)
    return np.stack([e1, e2, e3], axis=-1)


def quat_to_euler_zyx(q, eps=1e-6):
    """QuaterNet's qeuler(order='zyx') (asin argument clamped to +-(1-eps)), returns (x, y, z).

    This is the Euler convention of the official PVRNN evaluator, which reproduces the paper's
    CMU tables.
    """
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = np.moveaxis(q, -1, 0)
    ex = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    ey = np.arcsin(np.clip(2 * (w * y - x * z), -1 + eps, 1 - eps))
    ez = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([ex, ey, ez], axis=-1)


def expmap_to_euler_srnn(e):
    return rotmat_to_euler_srnn(expmap_to_rotmat(e))


def expmap_to_euler_zyx(e):
    return quat_to_euler_zyx(expmap_to_quat(e))
