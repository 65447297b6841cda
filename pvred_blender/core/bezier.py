"""One F-curve Bezier segment, as Blender plays it (numpy, no bpy): cutting it in two so that a key
can be added inside it without changing a frame of it (Extend Motion starting between two keys)."""
import numpy as np


def corrected_handles(p0, p1, p2, p3):
    """The handles Blender plays a segment with (its F-curve correction, the same in 3.4 and 5.0):
    a handle that reaches further along the frame axis than the segment is long is shortened, on
    its own, to that length. Points (2,) as (frame, value)."""
    p0, p1, p2, p3 = (np.asarray(p, dtype=np.float64) for p in (p0, p1, p2, p3))
    length = p3[0] - p0[0]
    h1, h2 = p0 - p1, p3 - p2
    if abs(h1[0]) > length:
        p1 = p0 - (length / abs(h1[0])) * h1
    if abs(h2[0]) > length:
        p2 = p3 - (length / abs(h2[0])) * h2
    return p1, p2


def frame_axis_runs_forward(p0, p1, p2, p3):
    """Whether the corrected control points' frames never go back (p0 <= p1 <= p2 <= p3): then the
    segment's frame grows with its parameter, and both halves of a cut need no correction."""
    p1, p2 = corrected_handles(p0, p1, p2, p3)
    x = [float(p0[0]), p1[0], p2[0], float(p3[0])]
    return all(a <= b + 1e-9 for a, b in zip(x, x[1:]))


def split_at_frame(p0, p1, p2, p3, frame):
    """The segment from key p0 (right handle p1) to key p3 (left handle p2) cut at `frame`, for a
    segment whose frame axis runs forward: (p0's new right handle, the new key's left handle, the
    new key, its right handle, p3's new left handle); the two halves play exactly what the whole did."""
    p0, p3 = np.asarray(p0, dtype=np.float64), np.asarray(p3, dtype=np.float64)
    p1, p2 = corrected_handles(p0, p1, p2, p3)
    lo, hi = 0.0, 1.0
    for _ in range(60):  # bisection on the parameter: the frame grows with it
        u = 0.5 * (lo + hi)
        if _point(p0, p1, p2, p3, u)[0] < frame:
            lo = u
        else:
            hi = u
    u = 0.5 * (lo + hi)
    a, b, c = p0 + u * (p1 - p0), p1 + u * (p2 - p1), p2 + u * (p3 - p2)
    ab, bc = a + u * (b - a), b + u * (c - b)
    return a, ab, ab + u * (bc - ab), bc, c


def _point(p0, p1, p2, p3, u):
    v = 1.0 - u
    return v ** 3 * p0 + 3 * v * v * u * p1 + 3 * v * u * u * p2 + u ** 3 * p3
