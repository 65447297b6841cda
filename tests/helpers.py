"""Small builders shared by the tests."""
import numpy as np
import torch

from model import data
from model.export import export
from model.network import PVRED
from pvred_blender.core import skeletons


def random_model_file(path, skeleton=skeletons.CMU, hidden=64, seed=0, velocity=True, position=True,
                      float16=False, out_scale=1.0, mask=None, fps=None):
    """A model file of random weights; fps: the data set's rate (CMU 60, else 25) unless given."""
    torch.manual_seed(seed)
    D = len(skeleton.pose_columns)
    net = PVRED(D, hidden, velocity, position, 0.2, 50, mask)
    with torch.no_grad():
        net.velocity_out.weight.mul_(out_scale)
        net.velocity_out.bias.mul_(out_scale)
    fps = fps or data.FPS.get(skeleton.name, 25.0)
    export(net, path, skeleton, True, 50, 25, {"command": "test"}, {"errors": {}}, float16=float16, fps=fps)
    return net


def joint_position_errors(skeleton, expmaps, truth_expmaps):
    """Per frame: mean distance of the skeleton's root-relative joint positions (dataset units)
    between two sequences of joint exp maps (n, J, 3), joint 0 the absolute orientation."""
    from pvred_blender.core import rotations, selfcheck
    P = selfcheck.relative_positions(skeleton, rotations.expmap_to_quat(expmaps))
    T = selfcheck.relative_positions(skeleton, rotations.expmap_to_quat(truth_expmaps))
    return np.linalg.norm(P - T, axis=-1).mean(axis=-1)


def plain_and_checked(engine, frames, n_history, n_future, context=50, fps=60.0, skeleton=skeletons.CMU):
    """Dataset-layout frames (the observed history, then the real future) -> (plain, checked, the
    check, the real future's exp maps, the observed window), as Extend Motion predicts them
    (planning.predict, self-check with backtests of at least 10 frames)."""
    from pvred_blender.core import planning
    both = planning.window_from_clip(skeleton, frames, fps)
    window = both.frames(0, n_history)
    p = planning.predict(engine, window, context, n_future, 10)
    return p.plain, p.joints, p.check, both.joint_expmaps[n_history:], window
