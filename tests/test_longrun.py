"""core/longrun.py: past the measured horizon a long extension eases into a loop of the observed
cycle (a real CMU walk) or into holding, and a short one is left as the network made it."""
import os

import numpy as np
import pytest

from pvred_blender.core import clips, longrun, planning, rootmotion, rotations, skeletons
from tests.paths import ROOT

CMU = skeletons.CMU
FPS = 60.0
WALK = os.path.join(ROOT, "pvred_blender", "samples", "cmu_walking_5.txt.gz")


@pytest.fixture(scope="module")
def walk():
    """The shipped CMU walk as an observed window (its root absolute, joint 0 the orientation)."""
    frames = clips.read_clip(WALK, CMU.n_columns)[::2]  # the file is at 120 fps, the model 60
    return planning.window_from_clip(CMU, frames, FPS)


def _drifting(window, n, seed=0):
    """n frames of a network that drifts away from the last observed pose (a random walk)."""
    rng = np.random.default_rng(seed)
    steps = rng.normal(0.0, 0.01, size=(n,) + window.joint_expmaps.shape[1:]).cumsum(axis=0)
    return window.joint_expmaps[-1] + steps


def test_the_walk_s_gait_cycle_is_found(walk):
    period = longrun.find_period(CMU, walk.joint_expmaps, FPS)
    assert period is not None and 0.9 <= period / FPS <= 1.3, period
    # a still pose, and motion that does not come round again, have none
    still = np.repeat(walk.joint_expmaps[-1:], 200, axis=0)
    assert longrun.find_period(CMU, still, FPS) is None
    assert longrun.find_period(CMU, _drifting(walk, 200), FPS) is None


def test_a_short_extension_is_left_as_the_network_made_it(walk):
    n = int(1.1 * FPS) + 1  # 1.1 s: the fallback would weigh under 5% at its last key
    network = _drifting(walk, n)
    joints, fallback, speed = longrun.settle(CMU, walk.joint_expmaps, network, FPS)
    assert fallback is None and np.array_equal(joints, network) and np.all(speed == 1.0)


def test_a_long_walk_eases_into_its_loop(walk):
    n = int(30 * FPS)
    network = _drifting(walk, n)
    joints, fallback, speed = longrun.settle(CMU, walk.joint_expmaps, network, FPS)
    assert fallback.kind == "loop" and np.all(speed == 1.0)
    start, ease, period = fallback.start, fallback.ease, fallback.period
    q = rotations.expmap_to_quat(joints)
    # the network's up to the horizon, exactly as it was
    np.testing.assert_allclose(q[:start], rotations.quat_continuity(rotations.expmap_to_quat(network[:start])),
                               atol=1e-9)
    # after the ease every body pose repeats with the observed period, turning only as the cycle did
    body = q[start + ease:, 1:]
    d = np.abs(np.sum(body[period:] * body[:-period], axis=-1))
    assert d.min() > 1 - 1e-9, d.min()
    # no jump anywhere: neighbouring frames are as close as the observed walk's
    step = 2 * np.arccos(np.clip(np.abs(np.sum(q[1:] * q[:-1], axis=-1)), 0, 1)).max()
    observed = rotations.expmap_to_quat(walk.joint_expmaps)
    observed_step = 2 * np.arccos(np.clip(np.abs(np.sum(observed[1:] * observed[:-1], axis=-1)), 0, 1)).max()
    assert step <= 2 * observed_step, (step, observed_step)
    # the heading: the network's at the horizon, turning on by the cycle's own turn per pass
    headings = np.unwrap(rootmotion.heading(rotations.expmap_to_rotmat(joints[:, 0])))
    cycle = np.unwrap(rootmotion.heading(rotations.expmap_to_rotmat(walk.joint_expmaps[[-period - 1, -1], 0])))
    per_pass = cycle[1] - cycle[0]
    later = headings[start + ease + period:] - headings[start + ease:-period]
    np.testing.assert_allclose(later, per_pass, atol=1e-6)


def test_motion_that_does_not_repeat_eases_into_holding(walk):
    observed = _drifting(walk, 200, seed=1)
    n = int(10 * FPS)
    network = _drifting(walk, n, seed=2)
    joints, fallback, speed = longrun.settle(CMU, observed, network, FPS)
    assert fallback.kind == "hold"
    start, ease = fallback.start, fallback.ease
    held = rotations.expmap_to_quat(network[start - 1])
    after = rotations.expmap_to_quat(joints[start + ease:])
    assert np.abs(np.sum(after * held, axis=-1)).min() > 1 - 1e-9
    # the root slows to a stop over the ease
    assert speed[start - 1] == 1.0 and np.all(np.diff(speed) <= 0) and np.all(speed[start + ease - 1:] == 0)
    assert "holding the pose" in fallback.phrase(FPS) and "past 1.0 s" in fallback.phrase(FPS)


def test_past_the_horizon_no_joint_turns_further_than_it_was_seen_to(walk):
    """A network whose joints drift far (0.05 rad a frame) is cut back, past the horizon, to the
    largest angle each joint had in the observed window, the loop, or the network's pose there."""
    rng = np.random.default_rng(3)
    n = int(10 * FPS)
    network = walk.joint_expmaps[-1] + rng.normal(0, 0.05, (n,) + walk.joint_expmaps.shape[1:]).cumsum(axis=0)
    joints, fallback, _ = longrun.settle(CMU, walk.joint_expmaps, network, FPS)
    angle = longrun.rotation_angles
    start = fallback.start
    seen = np.concatenate([angle(walk.joint_expmaps[:, 1:]), angle(network[start - 1:start, 1:])]).max(axis=0)
    assert np.all(angle(joints[start:, 1:]) <= seen + 1e-6)
    assert np.any(angle(network[start:, 1:]) > seen + 0.1)  # the network did go further
