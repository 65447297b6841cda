"""extend_motion's plan (core/planning.py) without Blender: the bundled CMU model on a rig with
the model's own rest pose, observing the shipped CMU walk."""
import os

import numpy as np
import pytest

from pvred_blender.core import planning, retarget, rootmotion, rotations, skeletons, timing
from pvred_blender.core.engine import Engine

MODEL = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "pvred_blender", "models", "cmu.npz")


def _dataset_rig_target(rng, unmapped_joints=()):
    """A Retarget onto a rig with the model's rest positions and random bone frames."""
    skel = skeletons.CMU
    bone_frames = rotations.expmap_to_quat(rng.normal(size=(skel.n_joints, 3)))
    rig = retarget.RigRest(skel.joint_names, skel.parents, bone_frames, retarget.model_rest_positions(skel))
    joint_bones = [None if name in unmapped_joints else j for j, name in enumerate(skel.joint_names)]
    return retarget.Retarget(skel, rig, joint_bones)


def _window(target, clip, end, scene_fps, n_frames, n_observed=50):
    """The ObservedWindow the Blender layer would read from a rig playing `clip` (25 fps), for
    n_frames scene frames to predict (bones between mapped ones at rest)."""
    step = timing.model_step(scene_fps, 25.0)
    times = timing.window_times(end, n_observed, step)
    clip = clip[-n_observed:]
    expmaps = clip[:, 3:].reshape(n_observed, -1, 3)
    positions, orientations = rootmotion.absolute_root(clip[:, :6], target.skeleton)
    identity = np.tile([1.0, 0.0, 0.0, 0.0], (n_observed, len(target.rig.names), 1))
    quats = rotations.quat_continuity(target.from_model(expmaps, identity), axis=0)
    n_future = planning.model_frames_needed(n_frames, step) + 1
    between = np.tile([1.0, 0.0, 0.0, 0.0], (n_future, len(target.rig.names), 1))
    return planning.ObservedWindow(times, step, scene_fps, clip, expmaps, quats, positions, orientations, between)


@pytest.mark.parametrize("scene_fps", [25.0, 24.0, 60.0])
def test_plan_keys_the_prediction_on_whole_frames(rng, cmu_clip, scene_fps):
    target = _dataset_rig_target(rng)
    engine = Engine(MODEL)
    clip = cmu_clip[::2][:80]
    window = _window(target, clip, end=120.0, scene_fps=scene_fps, n_frames=30)
    plan = planning.plan_extension(engine, target, window, 30, key_every=2)
    # every second frame, and the last one
    np.testing.assert_array_equal(plan.key_times, np.r_[np.arange(121.0, 151.0, 2.0), 150.0])
    assert plan.bone_quaternions.shape == (16, len(target.mapped), 4)
    assert plan.root_location.shape == (16, 3)
    # no hemisphere flip at the seam
    assert np.all(np.sum(plan.bone_quaternions[0] * window.bone_quaternions[-1, target.mapped], -1) > 0)
    # the keys are the network's prediction, resampled: at 25 fps frame 120 + k is model frame k
    if scene_fps == 25.0:
        prediction = engine.predict_clip(clip[-50:], planning.model_frames_needed(30, 1.0))
        expmaps = planning.predicted_joints(prediction, target.skeleton, window)
        identity = np.tile([1.0, 0.0, 0.0, 0.0], (len(expmaps), len(target.rig.names), 1))
        expected = target.from_model(expmaps, identity)[:, target.mapped][np.r_[0:30:2, 29]]
        np.testing.assert_allclose(np.abs(np.sum(plan.bone_quaternions * expected, -1)), 1.0, atol=1e-6)


def test_plan_continues_the_walk_forward(rng, cmu_clip):
    """The root keeps its last second's speed: the walk does not stop at the seam."""
    target = _dataset_rig_target(rng)
    window = _window(target, cmu_clip[::2][:80], end=100.0, scene_fps=25.0, n_frames=25)
    plan = planning.plan_extension(Engine(MODEL), target, window, 25)
    observed_speed = np.linalg.norm(window.root_positions[-1] - window.root_positions[-26]) / 25
    travelled = np.linalg.norm(target.root_position(plan.root_location[-1:])[0] - window.root_positions[-1]) / 25
    assert 0.75 * observed_speed < travelled < 1.25 * observed_speed


def test_fallback_between_bones_come_from_the_last_two_frames(rng, cmu_clip):
    """unmapped="hold": the bones between mapped ones hold their last observed rotation."""
    target = _dataset_rig_target(rng, unmapped_joints=("upperneck",))
    assert len(target.between) == 1
    window = _window(target, cmu_clip[::2][:80], end=100.0, scene_fps=25.0, n_frames=5)
    times = planning.source_times(window.end, window.step, 5)
    held = planning.between_bones_future(target, window, times, "hold")
    for bone in target.between:
        np.testing.assert_allclose(held[:, bone], np.repeat(window.bone_quaternions[-1:, bone], len(times), 0))


def test_root_in_place_keeps_the_ground_position_and_the_height(rng, cmu_clip):
    target = _dataset_rig_target(rng)
    window = _window(target, cmu_clip[::2][:80], end=100.0, scene_fps=25.0, n_frames=25)
    walking = planning.plan_extension(Engine(MODEL), target, window, 25)
    on_the_spot = planning.plan_extension(Engine(MODEL), target, window, 25, root_motion="in_place")
    p_walk = target.root_position(walking.root_location)
    p_spot = target.root_position(on_the_spot.root_location)
    last = window.root_positions[-1]
    assert np.linalg.norm(p_walk[-1, [0, 2]] - last[[0, 2]]) > 5.0  # CMU units: the walk goes on
    np.testing.assert_allclose(p_spot[:, [0, 2]], np.repeat(last[None, [0, 2]], 25, axis=0), atol=1e-9)
    np.testing.assert_allclose(p_spot[:, 1], p_walk[:, 1], atol=1e-9)  # the same height, frame by frame
    np.testing.assert_array_equal(on_the_spot.bone_quaternions, walking.bone_quaternions)


def test_blend_starts_at_the_old_motion_and_ends_at_the_new(rng):
    times = np.arange(101.0, 121.0)
    old = rotations.expmap_to_quat(rng.normal(scale=0.5, size=(20, 3, 3)))
    new = rotations.expmap_to_quat(rng.normal(scale=0.5, size=(20, 3, 3)))
    old_loc, new_loc = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    q, loc = planning.blend_from_old(times, 100.0, 10, old, -new, old_loc, new_loc)  # -new: the same rotations
    def angle(a, b):
        return 2 * np.arccos(np.clip(np.abs(np.sum(a * b, -1)), 0, 1))
    # one frame in: smoothstep(0.1) = 0.028 of the way, along the arc from the old rotation to the new
    np.testing.assert_allclose(angle(q[0], old[0]), timing.smoothstep(0.1) * angle(new[0], old[0]), atol=1e-9)
    assert angle(q[9:], new[9:]).max() < 1e-6 and np.allclose(loc[9:], new_loc[9:])
    assert np.all(np.sum(q * -new, axis=-1) >= 0)  # in the new keys' hemisphere
    np.testing.assert_allclose(loc[4], old_loc[4] + (new_loc[4] - old_loc[4]) * timing.smoothstep(0.5))
