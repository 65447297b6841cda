import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from model import train
from pvred_blender.core import modelfile
from pvred_blender.core.errors import PVREDError
from tests.paths import ROOT, SAMPLE_CLIP


@pytest.fixture(scope="module")
def tiny_cmu(tmp_path_factory):
    """A CMU-layout folder made of the shipped sample clip: two training files and one for validation."""
    root = tmp_path_factory.mktemp("cmu")
    for n in (1, 2, 3):
        d = root / "train" / "walking"
        d.mkdir(parents=True, exist_ok=True)
        shutil.copy(SAMPLE_CLIP, d / f"walking_{n}.txt.gz")
    return str(root)


def run_train(tiny_cmu, out, *extra):
    args = ["--dataset", "cmu", "--data-dir", tiny_cmu, "--out", str(out), "--hidden-size", "24",
            "--batch-size", "8", "--iterations", "4", "--val-every", "2", "--threads", "1", *extra]
    assert train.main(args) == 0
    return modelfile.load_model(str(out))


def test_train_exports_a_model_with_metadata(tiny_cmu, tmp_path):
    log = tmp_path / "log.jsonl"
    mf = run_train(tiny_cmu, tmp_path / "m.npz", "--log", str(log), "--seed", "3")
    t = mf.meta["training"]
    assert t["iterations"] == 4 and t["config"]["hidden_size"] == 24 and "python -m model.train" in t["command"]
    assert mf.meta["validation"]["errors"]["walking"] and len(mf.meta["validation"]["errors"]["walking"]) == 6
    assert [json.loads(line)["iteration"] for line in log.read_text().splitlines()] == [2, 4]
    assert mf.meta["skeleton"]["name"] == "cmu"
    assert mf.meta["switches"] == {"velocity": True, "position": True, "qt": True}


def test_keep_exports_keeps_each_validation_export(tiny_cmu, tmp_path):
    run_train(tiny_cmu, tmp_path / "k.npz", "--keep-exports")
    assert modelfile.load_model(str(tmp_path / "k_it2.npz")).meta["training"]["iterations"] == 2
    assert modelfile.load_model(str(tmp_path / "k_it4.npz")).meta["training"]["iterations"] == 4


def test_a_folder_of_bvh_files_trains_a_model_carrying_their_skeleton(tmp_path):
    from model import bvh
    from pvred_blender.core import clips, skeletons
    S = skeletons.CMU
    clip = clips.read_clip(SAMPLE_CLIP, S.n_columns)
    names = {j: "b_" + j for k, j in enumerate(S.joint_names) if S.children(k) or k == 0}
    (tmp_path / "takes").mkdir()
    bvh.write_bvh(tmp_path / "takes" / "a.bvh", S, clip[:220], 50, names, "YXZ")
    bvh.write_bvh(tmp_path / "takes" / "b.bvh", S, clip[110:], 50, names, "YXZ")
    out = tmp_path / "mine.npz"
    assert train.main(["--bvh-dir", str(tmp_path / "takes"), "--out", str(out), "--hidden-size", "16",
                       "--batch-size", "8", "--iterations", "3", "--val-every", "3", "--val-windows", "2",
                       "--threads", "1"]) == 0
    mf = modelfile.load_model(str(out))
    assert mf.meta["fps"] == 25.0 and mf.skeleton.name == "takes" and mf.skeleton.n_joints == 31
    assert mf.skeleton.joint_names[0] == "b_root" and mf.meta["validation"]["set"] == "BVH file b.bvh"
    # the skeleton is the files' own: same forward kinematics as the dataset's for the same motion
    skel, c, fps = bvh.read_bvh(tmp_path / "takes" / "a.bvh")
    inv = {v: k for k, v in names.items()}
    cols = [S.joint_names.index(inv[n]) for n in skel.joint_names]
    P1 = skeletons.forward_kinematics(S, clip[:220, 3:].reshape(220, -1, 3), clip[:220, :3])[:, cols]
    P2 = skeletons.forward_kinematics(skel, c[:, 3:].reshape(len(c), -1, 3), c[:, :3])
    assert fps == 50.0 and np.abs(P1 - P2).max() < 1e-5


def test_deterministic_with_seed(tiny_cmu, tmp_path):
    a = run_train(tiny_cmu, tmp_path / "a.npz", "--seed", "7")
    b = run_train(tiny_cmu, tmp_path / "b.npz", "--seed", "7")
    c = run_train(tiny_cmu, tmp_path / "c.npz", "--seed", "8")
    for k in a.weights:
        np.testing.assert_array_equal(a.weights[k], b.weights[k])
    assert not np.array_equal(a.weights["velocity_out.weight"], c.weights["velocity_out.weight"])


def test_resume_continues_where_it_stopped(tiny_cmu, tmp_path):
    full = run_train(tiny_cmu, tmp_path / "full.npz", "--seed", "5", "--checkpoint", str(tmp_path / "full.ckpt"),
                     "--checkpoint-every", "2")
    ck = tmp_path / "half.ckpt"
    args = ["--seed", "5", "--checkpoint", str(ck), "--checkpoint-every", "2"]
    run_train(tiny_cmu, tmp_path / "half.npz", *args, "--max-minutes", "0")  # stops after its first iteration
    resumed = run_train(tiny_cmu, tmp_path / "half.npz", *args, "--resume")
    assert resumed.meta["training"]["iterations"] == 4
    for k in full.weights:
        np.testing.assert_allclose(full.weights[k], resumed.weights[k], atol=1e-6)


def test_init_warm_starts_from_an_exported_model(tiny_cmu, tmp_path):
    first = run_train(tiny_cmu, tmp_path / "first.npz", "--seed", "1")
    second = run_train(tiny_cmu, tmp_path / "second.npz", "--seed", "1", "--init", str(tmp_path / "first.npz"),
                       "--lr", "0")
    for k in first.weights:
        np.testing.assert_array_equal(first.weights[k], second.weights[k])  # lr 0: unchanged weights
    assert second.meta["training"]["iterations_total"] == 8
    with pytest.raises(Exception, match="differs"):
        run_train(tiny_cmu, tmp_path / "x.npz", "--init", str(tmp_path / "first.npz"), "--no-velocity")


def test_init_with_velocity_scales_keeps_the_function(tiny_cmu, tmp_path):
    """--init into a scaled module unfolds the file's weights: at lr 0 the export is unchanged."""
    first = run_train(tiny_cmu, tmp_path / "first.npz", "--seed", "1")
    second = run_train(tiny_cmu, tmp_path / "second.npz", "--seed", "1", "--init", str(tmp_path / "first.npz"),
                       "--lr", "0", "--velocity-input-scale", "25", "--velocity-output-scale", "0.04")
    for k in first.weights:
        np.testing.assert_allclose(second.weights[k], first.weights[k], rtol=1e-6, atol=1e-7)
    assert second.meta["training"]["config"]["velocity_input_scale"] == 25


def test_gradient_clipping_limits_the_step(tiny_cmu, tmp_path):
    a = run_train(tiny_cmu, tmp_path / "a.npz", "--seed", "4", "--lr", "1e-2")
    b = run_train(tiny_cmu, tmp_path / "b.npz", "--seed", "4", "--lr", "1e-2", "--clip-grad", "1e-6")
    init = run_train(tiny_cmu, tmp_path / "c.npz", "--seed", "4", "--lr", "0")
    k = "velocity_out.weight"
    # Adam's step size hardly depends on the gradient's scale, but clipping to ~0 changes its direction
    # statistics; at least the clipped run must differ from the unclipped one and still move
    assert not np.array_equal(a.weights[k], b.weights[k])
    assert not np.array_equal(b.weights[k], init.weights[k])
    assert b.meta["training"]["config"]["clip_grad"] == 1e-6


def test_ablation_switches(tiny_cmu, tmp_path):
    mf = run_train(tiny_cmu, tmp_path / "gru.npz", "--no-velocity", "--no-position", "--no-qt", "--loss", "expmap_l2")
    assert mf.meta["switches"] == {"velocity": False, "position": False, "qt": False}
    assert mf.meta["training"]["config"]["loss"] == "expmap_l2"


@pytest.mark.slow  # two processes training: about 10 s
def test_torchrun_ddp_two_processes(tiny_cmu, tmp_path):
    torchrun = os.path.join(os.path.dirname(sys.executable), "torchrun")
    out = tmp_path / "ddp.npz"
    env = dict(os.environ, PYTHONPATH=ROOT, OMP_NUM_THREADS="1")
    r = subprocess.run([torchrun, "--nproc_per_node", "2", "--master_port", "29533", "-m", "model.train",
                        "--dataset", "cmu", "--data-dir", tiny_cmu, "--out", str(out), "--hidden-size", "16",
                        "--batch-size", "4", "--iterations", "2", "--val-every", "2", "--threads", "1"],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    mf = modelfile.load_model(str(out))
    assert mf.meta["training"]["world_size"] == 2


def test_train_bad_input(tmp_path):
    from pvred_blender.core.errors import PVREDError
    with pytest.raises(PVREDError, match="no CMU data folder"):
        train.main(["--dataset", "cmu", "--data-dir", str(tmp_path), "--out", str(tmp_path / "m.npz")])


def test_bad_velocity_scale_gives_one_line_and_no_file(tiny_cmu, tmp_path):
    from pvred_blender.core.errors import PVREDError
    for flag, value in (("--velocity-input-scale", "0"), ("--velocity-output-scale", "-1")):
        with pytest.raises(PVREDError, match="scale must be a positive number"):
            run_train(tiny_cmu, tmp_path / "m.npz", flag, value)
    assert not (tmp_path / "m.npz").exists()


def test_adamw_without_decay_takes_adams_steps():
    """The trainer's optimizer is AdamW; with weight decay 0 it must be the paper's Adam exactly."""
    import torch
    torch.manual_seed(0)
    p_adam = torch.nn.Parameter(torch.randn(5, 3))
    p_adamw = torch.nn.Parameter(p_adam.detach().clone())
    adam, adamw = torch.optim.Adam([p_adam], lr=1e-2), torch.optim.AdamW([p_adamw], lr=1e-2, weight_decay=0.0)
    for _step in range(5):
        g = torch.randn(5, 3)
        for p, opt in ((p_adam, adam), (p_adamw, adamw)):
            opt.zero_grad()
            p.grad = g.clone()
            opt.step()
    assert torch.equal(p_adam, p_adamw)


def test_weight_decay_shrinks_the_weights(tiny_cmu, tmp_path):
    plain = run_train(tiny_cmu, tmp_path / "a.npz", "--seed", "6", "--lr", "1e-2")
    zero = run_train(tiny_cmu, tmp_path / "b.npz", "--seed", "6", "--lr", "1e-2", "--weight-decay", "0")
    decayed = run_train(tiny_cmu, tmp_path / "c.npz", "--seed", "6", "--lr", "1e-2", "--weight-decay", "50")
    k = "cell.gate_weights.weight"
    np.testing.assert_array_equal(zero.weights[k], plain.weights[k])  # 0 is the default
    # each step multiplies by 1 - lr * wd = 0.5: after 4 steps the weights are a fraction of the plain run's
    assert np.linalg.norm(decayed.weights[k]) < 0.3 * np.linalg.norm(plain.weights[k])
    from pvred_blender.core.errors import PVREDError
    for value in ("-0.1", "nan"):
        with pytest.raises(PVREDError, match="--weight-decay must be 0 or a positive number"):
            run_train(tiny_cmu, tmp_path / "m.npz", "--weight-decay", value)
    assert not (tmp_path / "m.npz").exists()


def test_still_fraction_is_recorded_and_checked(tiny_cmu, tmp_path):
    mf = run_train(tiny_cmu, tmp_path / "still.npz", "--still-fraction", "0.5")
    assert mf.meta["training"]["config"]["still_fraction"] == 0.5
    with pytest.raises(PVREDError, match="--still-fraction must be between 0 and 1"):
        run_train(tiny_cmu, tmp_path / "m.npz", "--still-fraction", "-0.1")
    assert not (tmp_path / "m.npz").exists()


def test_mixed_horizons(tiny_cmu, tmp_path):
    mf = run_train(tiny_cmu, tmp_path / "mix.npz", "--predicted-long", "40", "--long-every", "2", "--clip-grad", "1.0")
    assert mf.meta["training"]["config"]["predicted_long"] == 40
    assert mf.meta["predicted_length"] == 25  # validation and the recorded training length stay 25


def test_mirror_doubles_the_training_sequences(shared_data, tmp_path):
    """--mirror on a small Human3.6M folder (S11's walking as both training subject S1 and
    validation subject S11): the model records twice the sequences and says they were mirrored."""
    for subject in ("S1", "S11"):
        d = tmp_path / "h3.6m" / "dataset" / subject
        d.mkdir(parents=True)
        for sub in (1, 2):
            shutil.copy(os.path.join(shared_data, "h3.6m", "dataset", "S11", f"walking_{sub}.txt.gz"), d)
    common = ["--dataset", "h36m", "--data-dir", str(tmp_path), "--train-subjects", "1", "--hidden-size", "16",
              "--batch-size", "8", "--iterations", "2", "--val-every", "2", "--threads", "1"]
    with pytest.warns(UserWarning):  # the other actions' files are missing
        assert train.main(common + ["--out", str(tmp_path / "plain.npz")]) == 0
        assert train.main(common + ["--out", str(tmp_path / "mirrored.npz"), "--mirror"]) == 0
    plain = modelfile.load_model(str(tmp_path / "plain.npz")).meta["training"]["data"]
    mirrored = modelfile.load_model(str(tmp_path / "mirrored.npz")).meta["training"]["data"]
    assert mirrored["sequences"] == 2 * plain["sequences"] == 8 and mirrored["frames"] == 2 * plain["frames"]
    assert "mirrored" in mirrored["description"] and "mirrored" not in plain["description"]


def test_mirror_refuses_a_skeleton_that_does_not_mirror(tiny_cmu, tmp_path):
    from pvred_blender.core.errors import PVREDError
    with pytest.raises(PVREDError, match="cannot be mirrored"):
        run_train(tiny_cmu, tmp_path / "m.npz", "--mirror")
    assert not (tmp_path / "m.npz").exists()


def test_observed_min_trains_on_shorter_windows_and_is_recorded(tiny_cmu, tmp_path, monkeypatch):
    seen = []
    forward = train.PVRED.forward

    def spy(net, observed, n_future):
        seen.append(observed.shape[1])
        return forward(net, observed, n_future)

    monkeypatch.setattr(train.PVRED, "forward", spy)
    mf = run_train(tiny_cmu, tmp_path / "short.npz", "--observed-min", "10", "--iterations", "12")
    assert mf.meta["observed_min"] == 10 and mf.meta["observed_length"] == 50
    # training steps draw lengths from 10..50 (validation always observes 50)
    assert min(seen) >= 10 and max(seen) <= 50 and len(set(seen)) > 3, seen
    plain = run_train(tiny_cmu, tmp_path / "plain.npz")
    assert "observed_min" not in plain.meta


@pytest.mark.parametrize("value", ["1", "51"])
def test_observed_min_out_of_range_gives_one_line_and_no_file(tiny_cmu, tmp_path, value):
    with pytest.raises(PVREDError, match="--observed-min must be between 2 and --observed"):
        run_train(tiny_cmu, tmp_path / "m.npz", "--observed-min", value)
    assert not (tmp_path / "m.npz").exists()


def test_joint_offsets_are_recorded_and_checked(tiny_cmu, tmp_path):
    mf = run_train(tiny_cmu, tmp_path / "offsets.npz", "--joint-offset-degrees", "45", "--joint-offset-fraction", "0.5")
    config = mf.meta["training"]["config"]
    assert config["joint_offset_degrees"] == 45 and config["joint_offset_fraction"] == 0.5
    for flag, value in (("--joint-offset-degrees", "200"), ("--joint-offset-fraction", "1.5")):
        with pytest.raises(PVREDError, match=f"{flag} must be between"):
            run_train(tiny_cmu, tmp_path / "m.npz", flag, value)
        assert not (tmp_path / "m.npz").exists()


def _converted_file(path, frames, names=("S1/walking_1/even|walking",)):
    """A converted data set file as experiments/convert_datasets.py writes it (data.save_converted)."""
    from model import data
    data.save_converted(path, [data.Sequence(n.split("|")[0], n.split("|")[1], f) for n, f in zip(names, frames)])
    return str(path)


def test_extra_data_fills_its_share_of_every_batch(tiny_cmu, tmp_path, monkeypatch):
    """--extra-data (another data set's motion on this skeleton): the run records it, and a quarter
    of every batch comes from it (its windows are told apart by a constant marker column)."""
    from model import data
    from pvred_blender.core import clips, skeletons
    clip = clips.read_clip(SAMPLE_CLIP, skeletons.CMU.n_columns)[::2]
    marked = clip.copy()
    marked[:, 60] = 7.0  # no real exp map holds 7 rad
    extra = _converted_file(tmp_path / "conv.npz", [marked])
    seen = []
    original = data.MixedSampler.sample

    def spy(self, n):
        batch = original(self, n)
        seen.append(float(np.mean(np.all(batch[:, :, 57] == 7.0, axis=1))))
        return batch
    monkeypatch.setattr(data.MixedSampler, "sample", spy)
    mf = run_train(tiny_cmu, tmp_path / "x.npz", "--extra-data", extra, "--extra-fraction", "0.25")
    assert seen and all(abs(s - 0.25) < 1e-9 for s in seen), seen
    described = mf.meta["training"]["data"]["description"]
    assert "0.25 of each batch from converted motion conv.npz" in described, described


def test_extra_data_in_the_wrong_layout_gives_one_line_and_no_file(tiny_cmu, tmp_path):
    wrong = _converted_file(tmp_path / "h36m.npz", [np.zeros((200, 99))])
    shape = r"h36m.npz: S1/walking_1/even has shape \(200, 99\), expected \(frames, 117\)"
    with pytest.raises(PVREDError, match=shape):
        run_train(tiny_cmu, tmp_path / "m.npz", "--extra-data", wrong)
    with pytest.raises(PVREDError, match="--extra-data: no file"):
        run_train(tiny_cmu, tmp_path / "m.npz", "--extra-data", str(tmp_path / "none.npz"))
    with pytest.raises(PVREDError, match="--extra-fraction must be between 0 and 1"):
        run_train(tiny_cmu, tmp_path / "m.npz", "--extra-data", wrong, "--extra-fraction", "2")
    assert not (tmp_path / "m.npz").exists()


def test_speeds_add_played_copies_and_are_recorded(tiny_cmu, tmp_path):
    """--speeds 0.8,1.25: three times the training sequences (each also played slower and faster),
    said in the model file; a bad list ends the run in one line before any file is written."""
    plain = run_train(tiny_cmu, tmp_path / "p.npz").meta["training"]["data"]
    played = run_train(tiny_cmu, tmp_path / "s.npz", "--speeds", "0.8,1.25").meta["training"]["data"]
    assert played["sequences"] == 3 * plain["sequences"]
    assert abs(played["frames"] - plain["frames"] * (1 + 1 / 0.8 + 1 / 1.25)) <= 2 * plain["sequences"]
    assert "played at speeds 0.8,1.25" in played["description"] and "speeds" not in plain["description"]
    with pytest.raises(PVREDError, match="--speeds: each speed must lie between 0.5 and 2"):
        run_train(tiny_cmu, tmp_path / "m.npz", "--speeds", "4")
    assert not (tmp_path / "m.npz").exists()


@pytest.mark.parametrize("flag,value,message", [
    ("--val-every", "0", "--val-every must be at least 1"), ("--hidden-size", "0", "--hidden-size must be at least 1"),
    ("--batch-size", "0", "--batch-size must be at least 1"), ("--iterations", "0", "--iterations must be at least 1"),
    ("--lr", "-1", "--lr must be 0 or a positive number"), ("--dropout", "1.5", "--dropout must be from 0 to below 1"),
    ("--loss", "bogus", "unknown loss 'bogus'"), ("--bvh-units", "0", "--bvh-units must be a positive number"),
    ("--out", "no_such_folder/m.npz", "there is no folder"), ("--log", "no_such_folder/l.jsonl", "there is no folder"),
])
def test_bad_settings_end_the_run_in_one_line_before_training(tiny_cmu, tmp_path, monkeypatch, flag, value, message):
    """Found by a researcher's trial: these ran (some for the whole training) and ended in tracebacks."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(PVREDError, match=message):
        run_train(tiny_cmu, tmp_path / "m.npz", flag, value)
    assert not (tmp_path / "m.npz").exists() and not (tmp_path / "no_such_folder").exists()


def test_name_tells_a_trained_model_from_the_bundled_one(tiny_cmu, tmp_path):
    assert run_train(tiny_cmu, tmp_path / "m.npz", "--name", "my walks").meta["name"] == "my walks"
    assert run_train(tiny_cmu, tmp_path / "d.npz").meta["name"] == "cmu"


def test_bvh_folder_and_dataset_must_agree(tmp_path):
    with pytest.raises(PVREDError, match="--dataset bvh needs --bvh-dir"):
        train.main(["--dataset", "bvh", "--out", str(tmp_path / "m.npz")])
    with pytest.raises(PVREDError, match="--bvh-dir trains on BVH files, but --dataset says h36m"):
        train.main(["--bvh-dir", str(tmp_path), "--dataset", "h36m", "--out", str(tmp_path / "m.npz")])


def test_resume_refuses_another_network_and_a_finished_run_and_keeps_the_loss_curve(tiny_cmu, tmp_path):
    import torch
    ck = tmp_path / "run.ckpt"
    args = ["--seed", "5", "--checkpoint", str(ck), "--checkpoint-every", "2"]
    run_train(tiny_cmu, tmp_path / "m.npz", *args, "--max-minutes", "0")  # stops after its first iteration
    saved = torch.load(ck, weights_only=True)
    assert saved["iteration"] == 1 and saved["loss_avg"] is not None
    with pytest.raises(PVREDError, match="made by a run with --hidden-size 24, this one asks for 32"):
        run_train(tiny_cmu, tmp_path / "m.npz", *args, "--resume", "--hidden-size", "32")
    run_train(tiny_cmu, tmp_path / "m.npz", *args, "--resume")
    with pytest.raises(PVREDError, match="is at iteration 4, at or past --iterations 4: nothing left to train"):
        run_train(tiny_cmu, tmp_path / "m.npz", *args, "--resume")
    log = tmp_path / "a.jsonl"
    run_train(tiny_cmu, tmp_path / "a.npz", "--seed", "5", "--log", str(log))
    log_resumed = tmp_path / "b.jsonl"
    args = ["--seed", "5", "--checkpoint", str(tmp_path / "b.ckpt"), "--checkpoint-every", "2",
            "--log", str(log_resumed)]
    run_train(tiny_cmu, tmp_path / "b.npz", *args, "--max-minutes", "0")
    run_train(tiny_cmu, tmp_path / "b.npz", *args, "--resume")
    losses = [[json.loads(line)["loss"] for line in open(f) if "loss" in json.loads(line)]
              for f in (log, log_resumed)]
    assert losses[0][-1] == pytest.approx(losses[1][-1], rel=1e-6), losses
