"""One F-curve Bezier segment, as Blender plays it (numpy, no bpy): cutting it in two so that a key
can be added inside it without changing a frame of it (Extend Motion starting between two keys)."""
import numpy as np


def corrected_handles(p0, p1, p2, p3):
    """The handles Blender plays a segment with (its F-curve correction): where the two handles
    reach further along the frame axis than the segment is long, both are shortened by one factor
    until they fit. Points (2,) as (frame, value)."""
    p0, p1, p2, p3 = (np.asarray(p, dtype=np.float64) for p in (p0, p1, p2, p3))
    h1, h2 = p0 - p1, p3 - p2
    reach, length = abs(h1[0]) + abs(h2[0]), abs(p3[0] - p0[0])
    if reach > length and reach > 0.0:
        fac = length / reach
        p1, p2 = p0 - fac * h1, p3 - fac * h2
    return p1, p2


def split_at_frame(p0, p1, p2, p3, frame):
    """The segment from key p0 (right handle p1) to key p3 (left handle p2) cut at `frame`:
    (p0's new right handle, the new key's left handle, the new key, its right handle, p3's new left
    handle); the two halves play exactly what the whole did."""
    p0, p3 = np.asarray(p0, dtype=np.float64), np.asarray(p3, dtype=np.float64)
    p1, p2 = corrected_handles(p0, p1, p2, p3)
    lo, hi = 0.0, 1.0
    for _ in range(60):  # the frame axis is monotonic in the parameter once the handles fit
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
