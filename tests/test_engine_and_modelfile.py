import json
import os

import numpy as np
import pytest
import torch

from model import data
from model.export import module_from_model
from pvred_blender.core import modelfile, skeletons
from pvred_blender.core.engine import Engine
from pvred_blender.core.errors import PVREDError
from tests.helpers import random_model_file


def torch_predict(net, obs, n, dtype=torch.float32):
    net = net.to(dtype).eval()
    with torch.no_grad():
        out = net(torch.tensor(obs, dtype=dtype), n).numpy()
    net.float()
    return out


@pytest.mark.slow  # about 3 s each, 13 s for the four
@pytest.mark.parametrize("switches", [(True, True), (False, True), (True, False), (False, False)])
def test_engine_equals_torch_on_real_cmu_windows(tmp_path, cmu_clip, switches):
    path = tmp_path / "m.npz"
    # weights scaled so the random network moves like a body (velocities of trained-model size);
    # float32 rounding then stays below 1e-5, as for the trained models
    net = random_model_file(path, skeletons.CMU, hidden=96, velocity=switches[0], position=switches[1], out_scale=0.1)
    eng = Engine(str(path))
    eng64 = Engine(str(path), dtype=np.float64)
    clip = cmu_clip[::2][:, 3:]
    obs = np.stack([clip[i:i + 50] for i in (0, 37, 80)])
    for n in (1, 25, 60):
        np.testing.assert_allclose(eng.predict(obs, n), torch_predict(net, obs, n), atol=1e-5, rtol=0)
        np.testing.assert_allclose(eng64.predict(obs, n), torch_predict(net, obs, n, torch.float64), atol=1e-10, rtol=0)
    for m in (2, 20, 50, 70):  # any number of observed frames
        np.testing.assert_allclose(eng.predict(clip[:m], 10), torch_predict(net, clip[None, :m], 10)[0],
                                   atol=1e-5, rtol=0)


def test_velocity_scales_are_folded_into_the_exported_weights(tmp_path, cmu_clip):
    """A module trained with --velocity-input-scale / --velocity-output-scale exports Eq. 8-9
    weights: the engine, which knows nothing of the scales, predicts what the module predicts."""
    from model.export import export
    from model.network import PVRED
    torch.manual_seed(4)
    D = len(skeletons.CMU.pose_columns)
    net = PVRED(D, 96, velocity_input_scale=50.0, velocity_output_scale=0.02)
    path = tmp_path / "scaled.npz"
    export(net, str(path), skeletons.CMU, True, 50, 25, {"command": "test"}, {"errors": {}})
    clip = cmu_clip[::2][:, 3:]
    obs = np.stack([clip[i:i + 50] for i in (0, 37, 80)])
    np.testing.assert_allclose(Engine(str(path)).predict(obs, 25), torch_predict(net, obs, 25), atol=1e-5, rtol=0)
    stored = modelfile.load_model(str(path)).weights["velocity_out.weight"]
    np.testing.assert_allclose(stored, 0.02 * net.velocity_out.weight.detach().numpy(), rtol=1e-6)
    # and back: the file loaded into a scaled module is the same function again
    again = PVRED(D, 96, velocity_input_scale=50.0, velocity_output_scale=0.02)
    again.load_paper_state_dict(module_from_model(modelfile.load_model(str(path))).state_dict())
    np.testing.assert_allclose(torch_predict(again, obs, 25), torch_predict(net, obs, 25), atol=1e-6, rtol=0)


def test_engine_equals_torch_on_real_h36m_windows(tmp_path, shared_data):
    path = tmp_path / "h.npz"
    seqs = data.load_h36m(shared_data, [11], actions=["walking", "smoking"])
    mask = data.active_columns(seqs, skeletons.H36M.pose_columns)
    net = random_model_file(path, skeletons.H36M, hidden=128, mask=mask, seed=3, out_scale=0.1)
    eng = Engine(str(path))
    obs = np.stack([s.frames[200:250, 3:] for s in seqs])
    np.testing.assert_allclose(eng.predict(obs, 100), torch_predict(net, obs, 100), atol=1e-5, rtol=0)
    np.testing.assert_allclose(Engine(str(path), dtype=np.float64).predict(obs, 100),
                               torch_predict(net, obs, 100, torch.float64), atol=1e-10, rtol=0)
    # the predicted always-zero columns stay exactly zero
    assert np.all(eng.predict(obs, 30)[:, :, ~mask] == 0)


def _with_inference(path, out, **settings):
    mf = modelfile.load_model(str(path))
    modelfile.save_model(str(out), mf.weights, {**mf.meta, "inference": settings})
    return str(out)


def test_mirror_average_is_the_torch_model_on_the_clip_and_its_mirror_image(tmp_path, shared_data):
    """predict_clip with mirror averaging on real S11 windows: the mean of the torch model's
    prediction and its mirrored prediction of the mirrored clip (to 1e-5), the same whether the
    setting comes from the model file or the caller, and symmetric: the mirrored clip gives the
    mirrored prediction. Without the setting, the plain prediction."""
    from pvred_blender.core import mirror
    skel = skeletons.H36M
    seqs = data.load_h36m(shared_data, [11], actions=["walking", "phoning"])
    mask = data.active_columns(seqs, skel.pose_columns)
    net = random_model_file(tmp_path / "h.npz", skel, hidden=64, mask=mask, seed=5, out_scale=0.1)
    clips_ = np.stack([s.frames[300:350] for s in seqs])
    mirrored = mirror.mirror_frames(skel, clips_)
    n = 30

    def torch_clip(c):
        out = np.repeat(c[:, -1:], n, axis=1)
        out[:, :, 3:] = torch_predict(net, c[:, :, 3:], n)
        return out
    want = mirror.average_frames(torch_clip(clips_), mirror.mirror_frames(skel, torch_clip(mirrored)))
    from_file = Engine(_with_inference(tmp_path / "h.npz", tmp_path / "avg.npz", mirror_average=True))
    assert from_file.mirror_average
    got = from_file.predict_clip(clips_, n)
    np.testing.assert_allclose(got, want, atol=1e-5, rtol=0)
    averaged = Engine(str(tmp_path / "h.npz"), mirror_average=True)
    np.testing.assert_allclose(averaged.predict_clip(clips_[0], n), want[0], atol=1e-5, rtol=0)
    np.testing.assert_allclose(from_file.predict_clip(mirrored, n), mirror.mirror_frames(skel, got), atol=1e-5, rtol=0)
    plain = Engine(str(tmp_path / "h.npz")).predict_clip(clips_, n)
    np.testing.assert_allclose(plain, torch_clip(clips_), atol=1e-5, rtol=0)
    assert np.abs(plain - got).max() > 1e-3  # the averaging changes the prediction
    not_averaged = Engine(tmp_path / "avg.npz", mirror_average=False)
    np.testing.assert_allclose(not_averaged.predict_clip(clips_, n), plain, atol=0)


def test_mirror_average_refuses_a_skeleton_that_does_not_mirror(tmp_path):
    random_model_file(tmp_path / "c.npz", skeletons.CMU, hidden=16)
    path = _with_inference(tmp_path / "c.npz", tmp_path / "c_avg.npz", mirror_average=True)
    with pytest.raises(PVREDError, match="cannot be mirrored"):
        Engine(path)
    with pytest.raises(PVREDError, match="bad inference settings"):  # refused when written, too
        _with_inference(tmp_path / "c.npz", tmp_path / "c_bad.npz", mirror_avg=True)
    assert not (tmp_path / "c_bad.npz").exists()


def test_bundled_models_load_and_match_torch(cmu_clip):
    folder = os.path.join(os.path.dirname(os.path.dirname(__file__)), "pvred_blender", "models")
    # the in-between networks (gap_*.npz) are matched to torch in tests/test_inbetween.py
    files = sorted(f for f in os.listdir(folder) if f.endswith(".npz") and not f.startswith("gap_")) \
        if os.path.isdir(folder) else []
    if not files:
        pytest.skip("no bundled model yet")
    for f in files:
        mf = modelfile.load_model(os.path.join(folder, f))
        eng = Engine(mf)
        net = module_from_model(mf)
        rng = np.random.default_rng(0)
        obs = rng.normal(scale=0.3, size=(2, 50, eng.pose_dim)) * eng.active_mask
        np.testing.assert_allclose(eng.predict(obs, 25), torch_predict(net, obs, 25), atol=1e-5, rtol=0)


def test_float16_model_stays_close(tmp_path, cmu_clip):
    random_model_file(tmp_path / "a.npz", hidden=64, seed=1)
    random_model_file(tmp_path / "b.npz", hidden=64, seed=1, float16=True)
    obs = cmu_clip[::2][:50, 3:]
    a = Engine(str(tmp_path / "a.npz")).predict(obs, 25)
    b = Engine(str(tmp_path / "b.npz")).predict(obs, 25)
    assert np.abs(a - b).max() < 5e-2
    assert os.path.getsize(tmp_path / "b.npz") < os.path.getsize(tmp_path / "a.npz")


def test_export_cli_measures_float16_and_a_bad_clip_writes_nothing(tmp_path, capsys):
    from model.export import main as export_main
    from tests.paths import SAMPLE_CLIP
    random_model_file(tmp_path / "a.npz", hidden=64, seed=1)
    with pytest.raises(PVREDError, match="no such file"):
        export_main([str(tmp_path / "a.npz"), str(tmp_path / "b.npz"), "--float16",
                     "--clip", str(tmp_path / "missing.txt")])
    assert not (tmp_path / "b.npz").exists()
    assert export_main([str(tmp_path / "a.npz"), str(tmp_path / "b.npz"), "--float16", "--clip", SAMPLE_CLIP]) == 0
    assert "max |float16 - float32|" in capsys.readouterr().out
    assert np.load(tmp_path / "b.npz")["cell.gate_weights.weight"].dtype == np.float16  # stored as float16


def test_model_file_round_trip(tmp_path):
    random_model_file(tmp_path / "m.npz")
    mf = modelfile.load_model(str(tmp_path / "m.npz"))
    assert mf.meta["format_version"] == modelfile.FORMAT_VERSION
    assert mf.skeleton.joint_names == skeletons.CMU.joint_names
    np.testing.assert_allclose(mf.skeleton.offsets, skeletons.CMU.offsets, atol=1e-6)
    assert mf.meta["fps"] == 60 and mf.meta["observed_length"] == 50  # a CMU model: the data set's 60 fps
    assert mf.meta["input_columns"] == list(range(3, 117))
    with np.load(tmp_path / "m.npz", allow_pickle=False) as z:  # loadable without pickle
        assert "meta" in z.files


def _rewrite(src, dst, change):
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    change(meta, arrays)
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(dst, **arrays)


@pytest.mark.parametrize("what,change,message", [
    ("missing key", lambda m, a: m.pop("skeleton"), "missing skeleton"),
    ("wrong shape", lambda m, a: a.__setitem__("velocity_out.bias", np.zeros(5, np.float32)),
     "velocity_out.bias has shape"),
    ("unknown version", lambda m, a: m.__setitem__("format_version", 99), "unknown model format version 99"),
    ("NaN weights", lambda m, a: a["cell.candidate_weights.weight"].__setitem__((0, 0), np.nan), "NaN"),
    ("other format", lambda m, a: m.__setitem__("format", "something.else"), "not a pvred_blender model file"),
    ("missing weight", lambda m, a: a.pop("cell.gate_weights.weight"), "missing weight cell.gate_weights.weight"),
    ("bad dtype", lambda m, a: a.__setitem__("velocity_out.bias", a["velocity_out.bias"].astype(np.float64)),
     "dtype float64"),
    ("observed_min above observed_length", lambda m, a: m.__setitem__("observed_min", 60),
     "2 <= observed_min <= observed_length, got 60 and 50"),
    ("observed_min not a number", lambda m, a: m.__setitem__("observed_min", "ten"), "observed lengths must be"),
    ("observed_length not a whole number", lambda m, a: m.__setitem__("observed_length", 50.5),
     "metadata observed_length must be a whole number from 2"),
])
def test_model_file_errors(tmp_path, what, change, message):
    good = tmp_path / "good.npz"
    random_model_file(good, hidden=16)
    bad = tmp_path / "bad.npz"
    _rewrite(good, bad, change)
    with pytest.raises(PVREDError) as err:
        modelfile.load_model(str(bad))
    text = str(err.value)
    assert message in text and str(bad) in text and "\n" not in text


def test_truncated_and_foreign_files(tmp_path):
    good = tmp_path / "good.npz"
    random_model_file(good, hidden=16)
    raw = good.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(raw[: len(raw) // 2])
    (tmp_path / "text.npz").write_text("hello")
    np.savez(tmp_path / "plain.npz", x=np.zeros(3))
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    os.replace(tmp_path / "obj.npy", tmp_path / "obj.npz")
    for name, msg in [("trunc.npz", "truncated"), ("text.npz", "not"), ("plain.npz", "no metadata"),
                      ("obj.npz", "model file"), ("absent.npz", "no such model file")]:
        with pytest.raises(PVREDError) as err:
            modelfile.load_model(str(tmp_path / name))
        assert msg in str(err.value) and name in str(err.value), (name, str(err.value))


def test_save_is_atomic_and_validates(tmp_path):
    net_path = tmp_path / "m.npz"
    random_model_file(net_path, hidden=16)
    mf = modelfile.load_model(str(net_path))
    weights = dict(mf.weights)
    weights["velocity_out.bias"] = np.full_like(weights["velocity_out.bias"], np.nan)
    target = tmp_path / "new.npz"
    with pytest.raises(PVREDError):
        modelfile.save_model(str(target), weights, mf.meta)
    assert not target.exists() and not any(p.name.endswith(".tmp.npz") for p in tmp_path.iterdir())


def test_engine_bad_input(tmp_path):
    random_model_file(tmp_path / "m.npz", hidden=16)
    eng = Engine(str(tmp_path / "m.npz"))
    with pytest.raises(PVREDError, match="expected"):
        eng.predict(np.zeros((50, 10)), 5)
    with pytest.raises(PVREDError, match="at least 2"):
        eng.predict(np.zeros((1, 114)), 5)
    with pytest.raises(PVREDError, match="at least 1"):
        eng.predict(np.zeros((50, 114)), 0)
    bad = np.zeros((50, 114))
    bad[3, 4] = np.nan
    with pytest.raises(PVREDError, match="NaN"):
        eng.predict(bad, 5)
    with pytest.raises(PVREDError, match="expected"):
        eng.predict_clip(np.zeros((50, 99)), 5)
    out = eng.predict_clip(np.zeros((50, 117)), 7)
    assert out.shape == (7, 117)
