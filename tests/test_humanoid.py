"""The bundled humanoid model (Model: Auto on rigs named like neither data set): what its file
says, and that it continues the shipped CMU walk better than holding the pose, in numpy."""
import os

import numpy as np
import pytest

from pvred_blender.core import selfcheck, skeletons
from pvred_blender.core.engine import Engine
from tests.helpers import joint_position_errors, plain_and_checked

MODELS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "pvred_blender", "models")
FPS = 60.0


@pytest.fixture(scope="module")
def engine():
    return Engine(os.path.join(MODELS, "humanoid.npz"))


def test_the_humanoid_file_is_a_cmu_skeleton_model_trained_on_both_data_sets(engine):
    meta = engine.model.meta
    assert meta["name"] == "humanoid" and meta["fps"] == FPS
    assert meta["skeleton"]["joint_names"] == list(skeletons.CMU.joint_names)
    described = meta["training"]["data"]["description"]
    assert "CMU mocap training files" in described and "h36m_train_as_cmu.npz" in described, described
    assert engine.self_check_shrink is not None  # its own trust table (BENCHMARKS.md "A model for any humanoid")


@pytest.mark.slow  # about 30 s
def test_it_beats_holding_the_pose_on_the_shipped_walk(engine, cmu_clip):
    """12 windows of the real CMU walk (60 fps), 50 observed frames: joint-position error of the
    plain and the checked prediction below holding's at 80, 160, 320 and 400 ms."""
    clip, n_future = cmu_clip[::2], 24
    n_history = selfcheck.history_frames(50, FPS)
    errors = {"plain": [], "checked": [], "hold": []}
    for e in np.linspace(n_history - 1, len(clip) - 1 - n_future, 12).astype(int):
        plain, checked, _, truth, window = plain_and_checked(engine, clip[e - n_history + 1:e + 1 + n_future],
                                                             n_history, n_future)
        hold = np.repeat(window.joint_expmaps[-1:], n_future, axis=0)
        for name, expmaps in (("plain", plain), ("checked", checked), ("hold", hold)):
            errors[name].append(joint_position_errors(skeletons.CMU, expmaps, truth))
    at = np.array([5, 10, 19, 24]) - 1  # 80, 160, 320, 400 ms at 60 fps
    mean = {k: np.mean(v, axis=0)[at] for k, v in errors.items()}
    assert np.all(mean["plain"] < mean["hold"]) and np.all(mean["checked"] < mean["hold"]), mean
