import numpy as np
import pytest
import torch

from model import rotations_torch as RT
from pvred_blender.core import rotations as R


def random_expmaps(rng, n):
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = rng.uniform(0, np.pi, size=(n, 1))
    return axis * angle


def rodrigues(e):
    """Reference: R = I + sin t K + (1 - cos t) K^2, written out independently."""
    t = np.linalg.norm(e)
    if t == 0:
        return np.eye(3)
    k = e / t
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K


def test_expmap_rotmat_matches_rodrigues(rng):
    e = random_expmaps(rng, 200)
    M = R.expmap_to_rotmat(e)
    for i in range(len(e)):
        np.testing.assert_allclose(M[i], rodrigues(e[i]), atol=1e-12)


def test_round_trips(rng):
    e = random_expmaps(rng, 500)
    np.testing.assert_allclose(R.quat_to_expmap(R.expmap_to_quat(e)), e, atol=1e-10)
    np.testing.assert_allclose(R.rotmat_to_expmap(R.expmap_to_rotmat(e)), e, atol=1e-8)
    q = R.expmap_to_quat(e)
    np.testing.assert_allclose(R.rotmat_to_quat(R.quat_to_rotmat(q)), q * np.sign(q[:, :1]), atol=1e-10)


def test_quaternion_product_matches_matrices(rng):
    a, b = R.expmap_to_quat(random_expmaps(rng, 50)), R.expmap_to_quat(random_expmaps(rng, 50))
    np.testing.assert_allclose(R.quat_to_rotmat(R.quat_multiply(a, b)), R.quat_to_rotmat(a) @ R.quat_to_rotmat(b),
                               atol=1e-12)
    np.testing.assert_allclose(R.quat_multiply(a, R.quat_conjugate(a)), np.tile([1, 0, 0, 0], (50, 1)), atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-7, 1e-3, np.pi - 1e-7, np.pi, np.pi + 1e-6])
def test_exp_map_near_zero_and_pi_is_finite(angle):
    e = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8]) * angle
    q = R.expmap_to_quat(e)
    back = R.quat_to_expmap(q)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(back))
    np.testing.assert_allclose(R.expmap_to_rotmat(back), rodrigues(e), atol=1e-9)
    et = torch.tensor(e, requires_grad=True)
    qt = RT.expmap_to_quat(et)
    qt.sum().backward()
    assert torch.isfinite(et.grad).all()


def test_srnn_euler_definition(rng):
    """e2 = -asin(R02), e1 = atan2(R12, R22), e3 = atan2(R01, R00), i.e. R = Rx(-e1) Ry(-e2) Rz(-e3)."""
    M = R.expmap_to_rotmat(random_expmaps(rng, 300))
    eul = R.rotmat_to_euler_srnn(M)
    np.testing.assert_allclose(eul[:, 1], -np.arcsin(M[:, 0, 2]))
    np.testing.assert_allclose(eul[:, 0], np.arctan2(M[:, 1, 2], M[:, 2, 2]))
    np.testing.assert_allclose(eul[:, 2], np.arctan2(M[:, 0, 1], M[:, 0, 0]))

    def rx(a): return R.expmap_to_rotmat(np.array([a, 0, 0]))
    def ry(a): return R.expmap_to_rotmat(np.array([0, a, 0]))
    def rz(a): return R.expmap_to_rotmat(np.array([0, 0, a]))
    for m, (e1, e2, e3) in zip(M[:20], eul[:20]):
        np.testing.assert_allclose(rx(-e1) @ ry(-e2) @ rz(-e3), m, atol=1e-10)


def test_srnn_euler_gimbal_case():
    for sign in (1.0, -1.0):
        M = np.array([[0.0, 0.6, sign], [0.8, 0.0, 0.0], [0.0, 0.0, 0.0]])
        e1, e2, e3 = R.rotmat_to_euler_srnn(M)
        assert e3 == 0.0
        assert e1 == pytest.approx(np.arctan2(0.6, sign))
        assert e2 == pytest.approx(np.pi / 2 if sign == -1.0 else -np.pi / 2)


def test_zyx_euler_recovers_composed_angles(rng):
    """QuaterNet 'zyx': q = qz * qy * qx, returned as (x, y, z)."""
    ang = rng.uniform(-1.2, 1.2, size=(100, 3))
    qx = R.expmap_to_quat(np.stack([ang[:, 0], 0 * ang[:, 0], 0 * ang[:, 0]], -1))
    qy = R.expmap_to_quat(np.stack([0 * ang[:, 1], ang[:, 1], 0 * ang[:, 1]], -1))
    qz = R.expmap_to_quat(np.stack([0 * ang[:, 2], 0 * ang[:, 2], ang[:, 2]], -1))
    q = R.quat_multiply(qz, R.quat_multiply(qy, qx))
    np.testing.assert_allclose(R.quat_to_euler_zyx(q), ang, atol=1e-9)


def test_quat_continuity(rng):
    e = random_expmaps(rng, 1)[0]
    # a smooth rotation through angle pi about one axis: the principal exp map flips there
    axis = e / np.linalg.norm(e)
    angles = np.linspace(2.8, 3.5, 30)
    q = R.expmap_to_quat(axis * angles[:, None])
    principal = R.quat_to_expmap(q)
    assert np.max(np.linalg.norm(np.diff(principal, axis=0), axis=1)) > 5.0  # the flip
    qc = R.quat_continuity(R.expmap_to_quat(principal))
    assert np.all(np.sum(qc[1:] * qc[:-1], axis=1) > 0)
    np.testing.assert_allclose(R.quat_to_rotmat(qc), R.expmap_to_rotmat(principal), atol=1e-9)


def test_torch_qt_matches_numpy(rng):
    e = random_expmaps(rng, 100)
    np.testing.assert_allclose(RT.expmap_to_quat(torch.tensor(e)).numpy(), R.expmap_to_quat(e), atol=1e-12)


def jacobian_eq11(e):
    """Eq. 11 of the paper; `top_scale` multiplies its first row (paper: 1, calculus: -1/2)."""
    n = np.linalg.norm(e)
    eh = e / n
    E = np.outer(eh, eh)
    top = np.sin(0.5 * n) * eh
    bottom = 0.5 * np.cos(0.5 * n) * E + np.sin(0.5 * n) / n * (np.eye(3) - E)
    return top, bottom


@pytest.mark.parametrize("scale", [1e-6, 1e-3, 0.1, 1.0, 3.0])
def test_qt_gradient_matches_eq11(rng, scale):
    """Autograd of the QT layer equals Eq. 11. The paper prints the first row as sin(|e|/2) e^T;
    d cos(|e|/2)/de is -1/2 sin(|e|/2) e^T (a typo in the paper): we check the rows below as
    printed and the first row with the factor -1/2, and that the printed one is not the gradient."""
    for _ in range(20):
        e = rng.normal(size=3)
        e = e / np.linalg.norm(e) * scale * rng.uniform(0.5, 1.0)
        J = torch.autograd.functional.jacobian(RT.expmap_to_quat, torch.tensor(e, dtype=torch.float64)).numpy()
        top, bottom = jacobian_eq11(e)
        np.testing.assert_allclose(J[1:], bottom, atol=1e-9, rtol=1e-6)
        np.testing.assert_allclose(J[0], -0.5 * top, atol=1e-9, rtol=1e-6)
        if scale >= 0.1:
            assert not np.allclose(J[0], top, atol=1e-3)


def test_slerp_and_power_take_the_shorter_arc(rng):
    from pvred_blender.core import rotations as r
    a, b = r.expmap_to_quat(rng.normal(scale=0.7, size=(2, 5, 3)))

    def angle(p, q):
        return 2 * np.arccos(np.clip(np.abs(np.sum(p * q, -1)), 0, 1))
    half = r.slerp(a, -b, 0.5)  # -b is the same rotation as b
    np.testing.assert_allclose(angle(half, a), angle(a, b) / 2, atol=1e-9)
    np.testing.assert_allclose(angle(half, b), angle(a, b) / 2, atol=1e-9)
    small = r.expmap_to_quat(rng.normal(scale=0.2, size=(5, 3)))  # three times its angle stays below pi
    identity = np.array([1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(angle(r.quat_power(small, 3.0), identity), 3 * angle(small, identity), atol=1e-9)
