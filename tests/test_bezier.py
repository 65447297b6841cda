"""core/bezier.py: a cut F-curve segment plays what the whole one did."""
import numpy as np

from pvred_blender.core import bezier


def _value_at(p0, p1, p2, p3, frame):
    """The segment's value at a frame, by solving its frame axis for the parameter (numpy roots)."""
    p1, p2 = bezier.corrected_handles(p0, p1, p2, p3)
    x = [p[0] for p in (p0, p1, p2, p3)]
    coeffs = [-x[0] + 3 * x[1] - 3 * x[2] + x[3], 3 * x[0] - 6 * x[1] + 3 * x[2], -3 * x[0] + 3 * x[1], x[0] - frame]
    u = [r.real for r in np.roots(coeffs) if abs(r.imag) < 1e-9 and -1e-9 <= r.real <= 1 + 1e-9][0]
    v = 1 - u
    return v ** 3 * p0[1] + 3 * v * v * u * p1[1] + 3 * v * u * u * p2[1] + u ** 3 * p3[1]


def test_both_halves_play_the_whole_segment():
    rng = np.random.default_rng(5)
    for _ in range(20):
        p0, p3 = np.array([10.0, rng.normal()]), np.array([14.0, rng.normal()])
        p1 = p0 + [rng.uniform(0.2, 2.0), rng.normal()]  # up to half the segment: no correction
        p2 = p3 - [rng.uniform(0.2, 2.0), rng.normal()]
        cut = rng.uniform(10.5, 13.5)
        right, left, key, key_right, p3_left = bezier.split_at_frame(p0, p1, p2, p3, cut)
        assert abs(key[0] - cut) < 1e-9
        for f in np.linspace(10.0, cut, 7):
            assert abs(_value_at(p0, right, left, key, f) - _value_at(p0, p1, p2, p3, f)) < 1e-7
        for f in np.linspace(cut, 14.0, 7):
            assert abs(_value_at(key, key_right, p3_left, p3, f) - _value_at(p0, p1, p2, p3, f)) < 1e-7


def test_a_handle_longer_than_its_segment_is_shortened_on_its_own():
    """As Blender plays it (checked in 3.4 and 5.0 by a review: handles at frames 2 and -1 on a
    segment from 0 to 3 play 0.428 at frame 1)."""
    p0, p3 = np.array([0.0, 0.0]), np.array([3.0, 1.0])
    p1, p2 = bezier.corrected_handles(p0, [4.0, 2.0], [1.0, 0.0], p3)  # only the first reaches past 3
    np.testing.assert_allclose(p1, [3.0, 1.5])
    np.testing.assert_allclose(p2, [1.0, 0.0])
    np.testing.assert_allclose(bezier.corrected_handles(p0, [2.0, 1.0], [-1.0, 0.0], p3)[1], [0.0, 0.25])
    assert not bezier.frame_axis_runs_forward(p0, [2.0, 1.0], [-1.0, 0.0], p3)  # crossing handles
    assert bezier.frame_axis_runs_forward(p0, [1.0, 2.0], [2.0, 5.0], p3)
