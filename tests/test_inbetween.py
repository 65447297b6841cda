"""Fill Gap's numpy core (pvred_blender/core/inbetween.py) and its trainer (model/train_gap.py)."""
import numpy as np
import pytest
import torch

from model import train_gap
from pvred_blender.core import clips, inbetween, planning, rotations, skeletons
from pvred_blender.core.errors import PVREDError
from tests.paths import ROOT

SAMPLE = f"{ROOT}/pvred_blender/samples/cmu_walking_5.txt.gz"
SKEL = skeletons.CMU


@pytest.fixture(scope="module")
def walk():
    """The shipped CMU walk at 30 fps: (joint quaternions, root positions)."""
    frames = clips.read_clip(SAMPLE, SKEL.n_columns)[::4]  # 120 Hz capture kept every 4th frame: 30 fps
    w = planning.window_from_clip(SKEL, frames, 30.0)
    return rotations.quat_continuity(rotations.expmap_to_quat(w.joint_expmaps), axis=0), w.root_positions


def test_basis_vanishes_with_its_slope_at_both_ends():
    s = np.array([0.0, 1e-6, 1 - 1e-6, 1.0])
    phi = inbetween.basis(s, 6)
    assert np.abs(phi[[0, 3]]).max() == 0.0
    assert np.abs(phi[[1, 2]]).max() < 1e-10  # s^2 at the ends: value and slope zero
    assert np.linalg.matrix_rank(inbetween.basis(np.linspace(0.05, 0.95, 20), 6)) == 6


def test_hermite_meets_both_ends_with_their_slopes():
    a, b, va, vb = np.array([1.0, 2.0]), np.array([3.0, -1.0]), np.array([0.5, 0.0]), np.array([-2.0, 1.0])
    eps = 1e-6
    at = inbetween.hermite(a, va, b, vb, np.array([0.0, eps, 1 - eps, 1.0]))
    assert np.allclose(at[0], a) and np.allclose(at[3], b)
    assert np.allclose((at[1] - at[0]) / eps, va, atol=1e-4) and np.allclose((at[3] - at[2]) / eps, vb, atol=1e-4)


def test_the_fill_is_continuous_at_both_seams_on_a_real_walk(walk):
    q, p = walk
    first, last = 40, 55
    ends = inbetween.ends_from_frames(SKEL, q, p, first, last, 10, 30.0)
    s = np.linspace(0, 1, 301)
    fq, fp = inbetween.fill(ends, SKEL, s)
    assert np.allclose(np.abs(np.sum(fq[0] * q[first], -1)), 1, atol=1e-9)
    assert np.allclose(np.abs(np.sum(fq[-1] * q[last], -1)), 1, atol=1e-9)
    assert np.allclose(fp[0], p[first]) and np.allclose(fp[-1], p[last])
    # the root's velocity at the ends is the motion's (per frame)
    span = last - first
    assert np.allclose((fp[1] - fp[0]) / (s[1] * span), p[first] - p[first - 1], rtol=0.05, atol=1e-3)


def test_the_fill_beats_linear_interpolation_on_a_real_walk(walk):
    q, p = walk
    errs = []
    for first in range(4, len(q) - 20, 4):
        last = first + 16
        ends = inbetween.ends_from_frames(SKEL, q, p, first, last, 2, 30.0)
        s = np.arange(1, last - first) / (last - first)
        fq, fp = inbetween.fill(ends, SKEL, s)
        lq = rotations.nlerp(q[first][None], q[last][None], s[:, None])
        lp = p[first] + s[:, None] * (p[last] - p[first])
        truth = train_gap.world_positions(SKEL, q[first + 1:last], p[first + 1:last])
        errs.append([np.linalg.norm(train_gap.world_positions(SKEL, a, b) - truth, axis=-1).mean()
                     for a, b in ((fq, fp), (lq, lp))])
    fill, linear = np.mean(errs, axis=0)
    assert fill < 0.8 * linear, (fill, linear)


def test_residuals_and_corrected_invert_each_other_and_ignore_the_heading(walk):
    q, p = walk
    first, last = 30, 60
    ends = inbetween.ends_from_frames(SKEL, q, p, first, last, 10, 30.0)
    s = np.arange(1, last - first) / (last - first)
    r = inbetween.residuals(ends, SKEL, q[first + 1:last], p[first + 1:last], s)
    qh, ph = inbetween.hermite_fill(ends, s)
    q2, p2 = inbetween.corrected(ends, SKEL, qh, ph, r)
    assert np.abs(np.abs(np.sum(q2 * q[first + 1:last], -1)) - 1).max() < 1e-9
    assert np.abs(p2 - p[first + 1:last]).max() < 1e-9
    from pvred_blender.core import rootmotion
    Y = rootmotion.yaw_matrix(np.array(1.1))  # the same motion facing elsewhere
    qy = q.copy()
    qy[:, 0] = rotations.rotmat_to_quat(rotations.quat_to_rotmat(q[:, 0]) @ Y)
    turned = inbetween.ends_from_frames(SKEL, qy, p @ Y, first, last, 10, 30.0)
    assert np.abs(inbetween.features(turned, SKEL) - inbetween.features(ends, SKEL)).max() < 1e-9
    r2 = inbetween.residuals(turned, SKEL, qy[first + 1:last], (p @ Y)[first + 1:last], s)
    assert np.abs(r2 - r).max() < 1e-9


def _trained(tmp_path, walk_clip):
    """A tiny in-between network trained a few steps on the shipped walk, exported."""
    cfg = train_gap.parse(["--dataset", "cmu", "--out", str(tmp_path / "gap.npz"), "--hidden", "16",
                           "--context", "4", "--n-basis", "3", "--dtype", "float32"])
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    clip = walk_clip
    x, r = train_gap.batch(SKEL, [clip], rng, 32, 9, cfg.context)
    sizes = [x.shape[1], 16, cfg.n_basis * r.shape[-1]]
    net = train_gap.GapNet(sizes, x.mean(0), np.maximum(x.std(0), 1e-3), np.ones(sizes[-1]))
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    for _ in range(3):
        loss = net(torch.as_tensor(x, dtype=torch.float32)).square().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    train_gap.export(cfg.out, net, cfg, SKEL, 30.0, [])
    return net, cfg, x


def test_the_numpy_network_matches_torch_to_1e_5(tmp_path):
    clip = train_gap.Clip(SKEL, clips.read_clip(SAMPLE, SKEL.n_columns)[::4], 30.0)
    net, cfg, x = _trained(tmp_path, clip)
    gap = inbetween.load_gap_model(cfg.out)
    with torch.no_grad():
        want = net(torch.as_tensor(x, dtype=torch.float32)).numpy().reshape(len(x), cfg.n_basis, -1)
    got = gap.coefficients(x)
    assert np.abs(got - want).max() < 1e-5 * max(1.0, np.abs(want).max())
    assert gap.meta["data"] == ["cmu"] and "commercial" in gap.meta["licence"]
    q, p = inbetween.fill(inbetween.ends_from_frames(SKEL, clip.q, clip.p, 20, 29, 4, 30.0), SKEL,
                          np.arange(1, 9) / 9, gap)
    assert q.shape == (8, SKEL.n_joints, 4) and np.all(np.isfinite(p))


def test_a_broken_in_between_file_is_refused_in_one_line(tmp_path):
    clip = train_gap.Clip(SKEL, clips.read_clip(SAMPLE, SKEL.n_columns)[::4], 30.0)
    _, cfg, _ = _trained(tmp_path, clip)
    gap = inbetween.load_gap_model(cfg.out)
    bad = dict(gap.weights)
    bad["layer0.weight"] = bad["layer0.weight"][:, :-1]
    with pytest.raises(PVREDError, match="layer0.weight has shape"):
        inbetween.save_gap_model(tmp_path / "bad.npz", bad, gap.meta)
    assert not (tmp_path / "bad.npz").exists()
    (tmp_path / "cut.npz").write_bytes((tmp_path / "gap.npz").read_bytes()[:3000])
    with pytest.raises(PVREDError) as err:
        inbetween.load_gap_model(tmp_path / "cut.npz")
    assert "\n" not in str(err.value) and "cut.npz" in str(err.value)
    with pytest.raises(PVREDError, match="not an in-between model file"):
        inbetween.load_gap_model(f"{ROOT}/pvred_blender/models/cmu.npz")


def test_the_bundled_in_between_networks_match_torch_to_1e_5():
    import glob
    paths = sorted(glob.glob(f"{ROOT}/pvred_blender/models/gap_*.npz"))
    assert paths, "no bundled in-between network"
    for path in paths:
        gap = inbetween.load_gap_model(path)
        sizes = [gap.layers[0][0].shape[1]] + [W.shape[0] for W, _ in gap.layers]
        net = train_gap.GapNet(sizes, gap.in_mean, gap.in_scale, gap.out_scale)
        with torch.no_grad():
            for layer, (W, b) in zip(net.layers, gap.layers):
                layer.weight.copy_(torch.as_tensor(W))
                layer.bias.copy_(torch.as_tensor(b))
        x = gap.in_mean + gap.in_scale * np.random.default_rng(0).normal(size=(4, len(gap.in_mean)))
        with torch.no_grad():
            want = net(torch.as_tensor(x, dtype=torch.float32)).numpy().reshape(4, gap.n_basis, -1)
        assert np.abs(gap.coefficients(x) - want).max() < 1e-5 * max(1.0, np.abs(want).max()), path
        assert gap.skeleton.name in path and 0 <= gap.network_seconds[0] <= gap.network_seconds[1]
