"""Torch versions of the rotation formulas the trainer differentiates through.

The numpy definitions (pvred_blender/core/rotations.py) are the reference; tests check these
against them and the gradient of the QT layer against the Jacobian of Eq. 11.
"""
import math

import torch

# |e| is computed as sqrt(|e|^2 + eps): finite gradients for the always-zero joints.
NORM_EPS = 1e-12


def expmap_to_quat(e):
    """Quaternion Transformation layer, Eq. 10: (..., 3) exp maps -> (..., 4) unit quaternions.

    q = (cos(|e|/2), sin(|e|/2)/|e| e). sin(x/2)/x is evaluated as sinc so it is finite at 0;
    autograd then yields Eq. 11 (with the first row's factor -1/2, see docs/paper-differences.md).
    """
    angle = torch.sqrt((e * e).sum(dim=-1, keepdim=True) + NORM_EPS)
    half_sinc = 0.5 * torch.sinc(angle / (2.0 * math.pi))  # torch.sinc(x) = sin(pi x)/(pi x)
    return torch.cat([torch.cos(0.5 * angle), half_sinc * e], dim=-1)
