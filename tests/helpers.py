"""Small builders shared by the tests."""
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
