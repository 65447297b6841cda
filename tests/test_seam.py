"""The seam blend (core/seam.py) on real CMU frames and through the engine."""
import re

import numpy as np
import pytest

from pvred_blender.core import engine, modelfile, rotations, seam, skeletons
from pvred_blender.core.errors import PVREDError
from tests.helpers import random_model_file

CMU = skeletons.CMU


def _joint_quats(frames):
    return rotations.expmap_to_quat(frames[..., 3:].reshape(frames.shape[:-1] + (CMU.n_joints, 3)))


def _angles(a, b):
    return 2 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0, 1))


def test_off_is_the_prediction_and_on_starts_at_the_observed_velocity(cmu_clip):
    clip = cmu_clip[::2]
    observed, real = clip[:50], clip[50:60]
    held = np.repeat(observed[-1:], 10, axis=0)  # a prediction that stops dead
    np.testing.assert_array_equal(seam.blend(observed, held, CMU, 0), held)
    out = seam.blend(observed, held, CMU, 4.0)
    q_obs, q_out = _joint_quats(observed), _joint_quats(out)
    steady_1 = rotations.quat_multiply(rotations.quat_multiply(q_obs[-1], rotations.quat_conjugate(q_obs[-2])),
                                       q_obs[-1])
    w = np.exp(-1 / 4.0)  # frame 1: this much of the way from the held pose to the steady one
    moved = _angles(q_out[0], q_obs[-1])
    assert np.allclose(moved, w * _angles(steady_1, q_obs[-1]), atol=1e-6)
    # the real next frames are nearer than holding the pose, and far frames are the prediction's
    assert _angles(q_out[:3], _joint_quats(real[:3])).mean() < _angles(_joint_quats(held[:3]),
                                                                        _joint_quats(real[:3])).mean()
    far = seam.blend(observed, np.repeat(observed[-1:], 80, axis=0), CMU, 4.0)
    assert _angles(_joint_quats(far[-1]), q_obs[-1]).max() < 1e-6  # exp(-20): nothing left of the velocity
    # always-still joints stay exactly still, root positions are the prediction's
    still = np.all(observed[:, 3:] == 0, axis=0)
    assert still.any() and np.all(out[:, 3:][:, still] == 0) and np.array_equal(out[:, :3], held[:, :3])


def test_increment_roots_are_held():
    observed = np.zeros((5, skeletons.H36M.n_columns))
    observed[:, 3] = np.linspace(0.0, 0.04, 5)  # a root turning faster and faster by increments
    pred = np.repeat(observed[-1:], 6, axis=0)
    out = seam.blend(observed, pred, skeletons.H36M, 3.0)
    np.testing.assert_allclose(out[:, 3:6], pred[:, 3:6], atol=1e-12)


def test_the_engine_takes_it_from_the_model_file(tmp_path, cmu_clip):
    random_model_file(tmp_path / "m.npz", out_scale=0.1)
    mf = modelfile.load_model(str(tmp_path / "m.npz"))
    meta = dict(mf.meta, inference={"seam_frames": 2.0})
    modelfile.save_model(str(tmp_path / "s.npz"), mf.weights, meta)
    clip = cmu_clip[::2][:50]
    plain = engine.Engine(str(tmp_path / "m.npz")).predict_clip(clip, 8)
    blended = engine.Engine(str(tmp_path / "s.npz")).predict_clip(clip, 8)
    np.testing.assert_allclose(blended, seam.blend(clip, plain, CMU, 2.0), atol=1e-9)
    assert engine.Engine(str(tmp_path / "s.npz"), seam_frames=0).seam_frames == 0


def test_skipped_joints_keep_the_prediction(tmp_path, cmu_clip):
    """seam_skip: the named joints are the network's, every other joint blends as before; a model
    file naming a joint its skeleton lacks is not written."""
    clip = cmu_clip[::2]
    observed, held = clip[:50], np.repeat(clip[49:50], 10, axis=0)
    skip = ("lthumb", "rtoes")
    out, full = seam.blend(observed, held, CMU, 3.0, skip), seam.blend(observed, held, CMU, 3.0)
    q_out, q_full, q_held = _joint_quats(out), _joint_quats(full), _joint_quats(held)
    skipped = np.isin(CMU.joint_names, skip)
    assert _angles(q_out[:, skipped], q_held[:, skipped]).max() < 1e-6
    assert _angles(q_out[:, ~skipped], q_full[:, ~skipped]).max() < 1e-6
    assert _angles(q_full[:, skipped], q_held[:, skipped]).max() > 1e-4  # those joints do move without the skip
    random_model_file(tmp_path / "m.npz", out_scale=0.1)
    mf = modelfile.load_model(str(tmp_path / "m.npz"))
    modelfile.save_model(str(tmp_path / "s.npz"), mf.weights,
                         dict(mf.meta, inference={"seam_frames": 3.0, "seam_skip": list(skip)}))
    e = engine.Engine(str(tmp_path / "s.npz"))
    assert e.seam_skip == skip
    plain = engine.Engine(str(tmp_path / "m.npz")).predict_clip(observed, 8)
    np.testing.assert_allclose(e.predict_clip(observed, 8), seam.blend(observed, plain, CMU, 3.0, skip), atol=1e-9)
    for bad, says in ((["lthumb", "tail"], "seam_skip: 'tail' is not a joint of the cmu skeleton"),
                      (["lthumb", "lthumb"], "seam_skip repeats 'lthumb'"),
                      ("lthumb", "seam_skip must be a list of joint names, got str")):
        with pytest.raises(PVREDError, match=re.escape(says)) as err:
            modelfile.save_model(str(tmp_path / "bad.npz"), mf.weights,
                                 dict(mf.meta, inference={"seam_frames": 3.0, "seam_skip": bad}))
        assert "\n" not in str(err.value)
        with pytest.raises(PVREDError, match=re.escape(says)):
            engine.Engine(str(tmp_path / "m.npz"), seam_skip=bad)
    assert not (tmp_path / "bad.npz").exists()
    from model.export import main as export_main
    with pytest.raises(PVREDError, match="--seam-skip: seam_skip: 'tail' is not a joint"):
        export_main([str(tmp_path / "m.npz"), str(tmp_path / "e.npz"), "--seam-skip", "lhand,tail"])
    assert not (tmp_path / "e.npz").exists()
    export_main([str(tmp_path / "m.npz"), str(tmp_path / "e.npz"), "--seam-skip", "lhand, rtoes"])
    assert engine.Engine(str(tmp_path / "e.npz")).seam_skip == ("lhand", "rtoes")
