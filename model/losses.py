"""Training losses. Eq. 13 (QT + mean absolute error) and the exp-map losses of the ablations."""
import torch

from pvred_blender.core.errors import PVREDError

from .rotations_torch import expmap_to_quat

LOSSES = ("qt_l1", "qt_l1_sign", "expmap_l1", "expmap_l2")


def qt_l1(pred, target):
    """Eq. 13: mean absolute error between QT(prediction) and QT(ground truth)."""
    return (expmap_to_quat(_joints(pred)) - expmap_to_quat(_joints(target))).abs().mean()


def qt_l1_sign(pred, target):
    """Eq. 13 made sign-invariant per joint: min(|q_p - q_g|_1, |q_p + q_g|_1) / 4.

    Deviation from the paper (an ablation flag): the data's exp maps flip e -> ~-e near |e| = pi,
    which is q -> -q, the same rotation; plain Eq. 13 charges up to 2 per joint for it.
    """
    qp, qg = expmap_to_quat(_joints(pred)), expmap_to_quat(_joints(target))
    return torch.minimum((qp - qg).abs().sum(-1), (qp + qg).abs().sum(-1)).mean() / 4.0


def expmap_l1(pred, target):
    return (pred - target).abs().mean()


def expmap_l2(pred, target):
    return ((pred - target) ** 2).mean()


def _joints(pose):
    return pose.reshape(*pose.shape[:-1], -1, 3)


def get_loss(name):
    try:
        return {"qt_l1": qt_l1, "qt_l1_sign": qt_l1_sign, "expmap_l1": expmap_l1, "expmap_l2": expmap_l2}[name]
    except KeyError:
        raise PVREDError(f"unknown loss {name!r} ({', '.join(LOSSES)})") from None
