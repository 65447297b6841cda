"""The numpy pieces the Blender layer stands on: bone-space conversion, root conventions,
root-motion continuation, frame-rate resampling (no Blender needed)."""
import numpy as np

from pvred_blender.core import bonespace, rootmotion, rotations, skeletons, timing


def test_bonespace_round_trip_and_axes(rng):
    e = rng.normal(size=(6, 5, 3)) * 0.9
    q = bonespace.dataset_to_armature_local(e)
    back = bonespace.armature_local_to_dataset(q)
    np.testing.assert_allclose(rotations.expmap_to_rotmat(back), rotations.expmap_to_rotmat(e), atol=1e-12)
    # the dataset's local rotation Rodrigues(-e), about Blender's axes
    C = skeletons.DATASET_TO_BLENDER
    np.testing.assert_allclose(rotations.quat_to_rotmat(q), C @ rotations.expmap_to_rotmat(-e) @ C.T, atol=1e-12)
    v = rng.normal(size=(4, 3))
    v_blender = bonespace.dataset_to_blender_vector(v, 0.001)
    np.testing.assert_allclose(bonespace.blender_to_dataset_vector(v_blender, 0.001), v)


def test_root_conventions_round_trip(rng, cmu_clip):
    c = cmu_clip[::2][:60, :6]
    pos, G = rootmotion.absolute_root(c, skeletons.CMU)
    np.testing.assert_allclose(rootmotion.relative_root(pos, G, skeletons.CMU), c, atol=1e-9)
    inc = np.concatenate([rng.normal(size=(40, 3)) * 5, rng.normal(size=(40, 3)) * 0.02], 1)
    start = (np.array([10.0, 900.0, -3.0]), rotations.expmap_to_rotmat(np.array([0.1, 1.2, -0.2])))
    pos, G = rootmotion.absolute_root(inc, skeletons.H36M, start)
    np.testing.assert_allclose(rootmotion.relative_root(pos, G, skeletons.H36M, start), inc, atol=1e-9)
    # one 25 fps step holds two 50 fps increments
    p1, G1 = rootmotion.absolute_root(np.array([[0, 0, 10.0, 0, 0.1, 0]]), skeletons.H36M)
    np.testing.assert_allclose(p1[0], [0, 0, 20.0])
    np.testing.assert_allclose(G1[0], rotations.expmap_to_rotmat(np.array([0, 0.2, 0])), atol=1e-12)


def _yaw(a):
    return rotations.expmap_to_rotmat(np.stack([np.zeros_like(a), a, np.zeros_like(a)], -1))


def test_root_continuation_follows_heading():
    T = 30
    # walking along +z at 10 units a frame while facing +z (heading 0)
    pos = np.stack([np.zeros(T), np.full(T, 900.0), 10.0 * np.arange(T)], 1)
    G = _yaw(np.zeros(T))
    ahead = rootmotion.continue_root(pos, G, _yaw(np.zeros(10)))
    np.testing.assert_allclose(ahead[:, 2], pos[-1, 2] + 10.0 * np.arange(1, 11))
    np.testing.assert_allclose(ahead[:, :2], np.tile(pos[-1, :2], (10, 1)))
    # the predicted body turns by 90 degrees: the walk turns with it, at the same speed
    turned = rootmotion.continue_root(pos, G, _yaw(np.full(10, np.pi / 2)))
    steps = np.diff(np.concatenate([pos[-1:], turned]), axis=0)
    np.testing.assert_allclose(np.linalg.norm(steps, axis=1), 10.0)
    assert abs(steps[-1, 2]) < 1e-9 and abs(abs(steps[-1, 0]) - 10.0) < 1e-9
    # rising while walking (the end of a bob, a step up): the height is held, the walk goes on
    rising = pos + np.stack([np.zeros(T), 2.0 * np.arange(T), np.zeros(T)], 1)
    on = rootmotion.continue_root(rising, G, _yaw(np.zeros(100)))
    np.testing.assert_allclose(on[:, 1], rising[-1, 1])
    np.testing.assert_allclose(on[:, 2], rising[-1, 2] + 10.0 * np.arange(1, 101))
    # standing still stays put
    still = rootmotion.continue_root(np.tile(pos[-1], (T, 1)), G, _yaw(np.zeros(5)))
    np.testing.assert_allclose(still, np.tile(pos[-1], (5, 1)))


def test_resampling_between_frame_rates(rng):
    src = np.arange(10) * 1.2
    vals = rng.normal(size=(10, 3))
    dst = np.array([0.0, 1.2, 3.0, 10.8])
    out = timing.resample_linear(src, vals, dst)
    np.testing.assert_allclose(out[[0, 1, 3]], vals[[0, 1, 9]])
    np.testing.assert_allclose(out[2], vals[2] + (3.0 - 2.4) / 1.2 * (vals[3] - vals[2]))
    q = rotations.expmap_to_quat(np.cumsum(rng.normal(size=(10, 2, 3)) * 0.05, axis=0))
    q[3] *= -1  # a sign flip in the source must not make the interpolation pass through zero
    r = timing.resample_quaternions(src, q, np.linspace(0, 10.8, 37))
    np.testing.assert_allclose(np.linalg.norm(r, axis=-1), 1.0)
    assert np.all(np.sum(r[1:] * r[:-1], axis=-1) > 0.99)
    assert timing.model_step(30) == 1.2
    np.testing.assert_allclose(timing.window_times(100.0, 3, 1.2), [97.6, 98.8, 100.0])


def test_straight_on_keeps_the_ground_velocity_and_holds_the_height():
    """A travel bone lying along world z (its local y is up): its local y velocity is taken out,
    the rest continues at the mean velocity of the frames given."""
    to_world = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # local y -> world z
    times = np.array([0.0, 2.0, 4.0])
    locations = np.array([[0.0, 0.0, 0.0], [1.0, 0.3, 0.5], [2.0, 0.2, 1.0]])  # x: 0.5, z: 0.25 per frame
    got = rootmotion.straight_on(times, locations, np.array([5.0, 8.0]), to_world)
    np.testing.assert_allclose(got, [[2.5, 0.2, 1.25], [4.0, 0.2, 2.0]])
    np.testing.assert_allclose(rootmotion.straight_on(times[:1], locations[:1], [3.0], to_world), [[0.0, 0.0, 0.0]])


def test_moving_names_the_joints_above_a_set():
    """skeletons.moving: a joint is moving iff one of its descendants is in the mask (not itself)."""
    parents = [-1, 0, 1, 2, 0, 4]  # root; a chain 1-2-3; a chain 4-5
    mask = np.array([False, False, True, False, False, False])
    assert skeletons.moving(parents, mask).tolist() == [True, True, False, False, False, False]
    mask = np.array([True] * 6)
    assert skeletons.moving(parents, mask).tolist() == [True, True, True, False, True, False]
    wrist, thumb_end = skeletons.CMU.joint_names.index("lwrist"), skeletons.CMU.joint_names.index("lthumb_end")
    only_thumb_end = np.arange(skeletons.CMU.n_joints) == thumb_end
    assert skeletons.moving(skeletons.CMU.parents, only_thumb_end)[wrist]
