import gzip
import pathlib

import numpy as np
import pytest

from model import data
from pvred_blender.core import clips, skeletons
from pvred_blender.core.errors import PVREDError


def write(path, rows):
    path.parent.mkdir(parents=True, exist_ok=True)
    text = "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n"
    if str(path).endswith(".gz"):
        with gzip.open(path, "wt") as f:
            f.write(text)
    else:
        path.write_text(text)


def test_txt_and_gz_read_the_same(tmp_path, rng):
    a = rng.normal(size=(30, 99))
    write(tmp_path / "a.txt", a)
    write(tmp_path / "a.txt.gz", a)
    np.testing.assert_allclose(clips.read_clip(tmp_path / "a.txt", 99), a)
    np.testing.assert_allclose(clips.read_clip(tmp_path / "a.txt.gz", 99), a)


def test_bad_clip_files(tmp_path, rng):
    write(tmp_path / "cols.txt", rng.normal(size=(5, 98)))
    nan = rng.normal(size=(5, 99))
    nan[2, 7] = np.nan
    write(tmp_path / "nan.txt", nan)
    write(tmp_path / "ok.txt.gz", rng.normal(size=(400, 99)))
    raw = (tmp_path / "ok.txt.gz").read_bytes()
    (tmp_path / "trunc.txt.gz").write_bytes(raw[: len(raw) // 2])
    (tmp_path / "ragged.txt").write_text("1,2,3\n4,5\n")
    (tmp_path / "words.txt").write_text("a,b,c\n")
    cases = {"cols.txt": "98 columns, expected 99", "nan.txt": "NaN or infinite value at frame 2, column 7",
             "trunc.txt.gz": "truncated", "ragged.txt": "different column counts", "words.txt": "not numeric",
             "missing.txt": "no such file"}
    for name, msg in cases.items():
        with pytest.raises(PVREDError) as err:
            clips.read_clip(tmp_path / name, None if name in ("ragged.txt", "words.txt") else 99)
        assert msg in str(err.value) and name in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_downsample_keeps_every_second_frame(rng):
    a = rng.normal(size=(11, 6))
    np.testing.assert_array_equal(clips.downsample(a), a[0::2])
    np.testing.assert_array_equal(clips.downsample(a, 2, 1), a[1::2])


def fake_h36m(root, rng, present):
    for subject, action, subact, frames in present:
        write(root / "dataset" / f"S{subject}" / f"{action}_{subact}.txt.gz", rng.normal(size=(frames, 99)) * 0.1)
    return root


def test_h36m_loader_skips_missing_files_with_warning(tmp_path, rng):
    root = fake_h36m(tmp_path / "h3.6m", rng, [(1, "walking", 1, 400), (1, "walking", 2, 300)])
    with pytest.warns(UserWarning, match="skipping missing file S1/eating_1"):
        seqs = data.load_h36m(str(root), [1], actions=["walking", "eating"], phases=(0, 1))
    assert [s.name for s in seqs] == ["S1/walking_1/even", "S1/walking_1/odd", "S1/walking_2/even", "S1/walking_2/odd"]
    assert len(seqs[0].frames) == 200 and len(seqs[3].frames) == 150
    # the data-folder forms a user may pass
    for form in (root, root / "dataset", tmp_path):
        assert data.h36m_root(str(form)).endswith("dataset")


def test_missing_data_folder(tmp_path):
    with pytest.raises(PVREDError, match="no Human3.6M data folder"):
        data.load_h36m(str(tmp_path / "nowhere"), [1])
    with pytest.raises(PVREDError, match="no CMU data folder"):
        data.load_cmu(str(tmp_path), "train")


def test_window_sampler_is_uniform_over_windows(rng):
    seqs = [data.Sequence("a", "a", np.arange(100.0)[:, None].repeat(6, 1)),
            data.Sequence("b", "b", 1000 + np.arange(80.0)[:, None].repeat(6, 1)),
            data.Sequence("short", "c", np.zeros((10, 6)))]
    s = data.WindowSampler(seqs, 75, np.arange(3, 6), np.random.default_rng(0))
    assert len(s.starts) == 26 + 6
    batch = s.sample(4000)
    assert batch.shape == (4000, 75, 3)
    # windows are contiguous frames of one sequence
    assert np.all(np.diff(batch[:, :, 0], axis=1) == 1)
    from_b = np.mean(batch[:, 0, 0] >= 1000)
    assert abs(from_b - 6 / 32) < 0.03
    with pytest.raises(PVREDError, match="no sequence has the 75 frames"):
        data.WindowSampler(seqs[2:], 75, np.arange(3, 6), np.random.default_rng(0))


def test_still_fraction_draws_from_the_least_moving_windows():
    # sequence "a" stands still from frame 59 on, "b" moves at a constant speed throughout
    a = np.concatenate([np.arange(60.0), np.full(60, 59.0)])[:, None].repeat(6, 1)
    b = 1000 + np.arange(120.0)[:, None].repeat(6, 1)
    seqs = [data.Sequence("a", "a", a), data.Sequence("b", "b", b)]
    s = data.WindowSampler(seqs, 20, np.arange(3, 6), np.random.default_rng(0), still_fraction=0.5, still_from=10)
    # 202 windows; those of "a" starting at 50..100 do not move from frame 9 (the last before
    # still_from) on: 51 of them, a quarter, and exactly the still set
    np.testing.assert_array_equal(s.still_starts, np.arange(50, 101))
    batch = s.sample(1000)
    assert np.all(np.diff(batch[:, :, 0], axis=1) >= 0)  # still contiguous windows of one sequence
    standing = np.ptp(batch[:, 9:, 0], axis=1) == 0
    # the last 500 come from the still set; the first 500 are uniform (a quarter of them standing)
    assert standing[500:].all()
    assert abs(standing[:500].mean() - 51 / 202) < 0.06
    with pytest.raises(PVREDError, match="--still-fraction must be between 0 and 1"):
        data.WindowSampler(seqs, 20, np.arange(3, 6), np.random.default_rng(0), still_fraction=1.5)


def test_real_data_layout(shared_data):
    seqs = data.load_h36m(shared_data, [11], actions=["walking"], phases=(0, 1))
    assert seqs[0].frames.shape[1] == 99
    mask = data.active_columns(data.load_h36m(shared_data, [1], phases=(0,)), skeletons.H36M.pose_columns)
    # protocol.md: 45 of the 99 columns are always zero; 3 of the 54 used are root translation
    assert mask.sum() == 51
    cmu = data.load_cmu(shared_data, "train", actions=["walking"])
    val = data.load_cmu(shared_data, "validation", actions=["walking", "directing_traffic"])
    assert [s.name for s in val] == ["validation/walking_5/even", "validation/directing_traffic_4/even"]
    assert "train/walking_5/even" not in [s.name for s in cmu] and cmu[0].frames.shape[1] == 117


def test_cmu_frames_are_60_per_second():
    """The shipped CMU walk (every second frame, as the loaders keep) repeats its gait cycle after
    about a second at data.FPS["cmu"]; read as 25 fps it would be a 2.6 s stride."""
    sample = clips.read_clip(str(pathlib.Path(__file__).parents[1] / "pvred_blender" / "samples"
                                 / "cmu_walking_5.txt.gz"), skeletons.CMU.n_columns)
    frames = clips.downsample(sample, 2, 0)
    seconds = data.gait_cycle_frames(frames, skeletons.CMU.joint_names.index("lfemur")) / data.FPS["cmu"]
    assert 0.9 < seconds < 1.4, seconds
    assert data.FPS["h36m"] == 25.0
