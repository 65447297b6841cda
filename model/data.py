"""Human3.6M and CMU data sets: file discovery, downsampled sequences, training windows.

Layouts: h3.6m/dataset/S{n}/{action}_{subact}.txt[.gz] (Human3.6M, 15 actions, subactions 1 and 2,
50 fps, 99 columns: root translation, then the exp maps of 32 joints) and
cmu_mocap/{train,test}/{action}/{action}_{n}.txt[.gz] (CMU, 8 actions, 117 columns: root position,
then the exp maps of 38 joints); both keep every second frame (the protocol's downsampling).
Missing files are skipped with a warning, as the public copies lack some.

Frame rates after that downsampling (FPS): Human3.6M 25 fps. CMU **60 fps**, not 25: the CMU
database is captured at 120 Hz and the published exp-map files keep every frame. Measured: a walk's
gait cycle (the first autocorrelation peak of lfemur) spans 64-74 kept frames in 4 of the 5 CMU
walking files (the fifth: 145, two cycles), 1.1-1.2 s at 60 fps, as long as Human3.6M S11's 30
frames at 25 fps (gait_cycle_frames; tests/test_data.py checks the shipped sample). The protocol and the paper count
CMU horizons in frames (its "80 ms" is 2 frames); a model's file records the real rate, so Blender
plays its frames at the speed they were captured.
"""
import hashlib
import json
import os
import warnings
from dataclasses import dataclass

import numpy as np

from pvred_blender.core import clips, skeletons
from pvred_blender.core.atomic import atomic_path
from pvred_blender.core.errors import PVREDError

H36M_ACTIONS = ("walking", "eating", "smoking", "discussion", "directions", "greeting", "phoning",
                "posing", "purchases", "sitting", "sittingdown", "takingphoto", "waiting",
                "walkingdog", "walkingtogether")
H36M_TRAIN_SUBJECTS = (1, 6, 7, 8, 9)   # the standard list adds 11; here S11 is the validation subject
H36M_VALIDATION_SUBJECT = 11            # the test subject S5 is not in the training data folder
H36M_TEST_SUBJECT = 5
CMU_ACTIONS = ("basketball", "basketball_signal", "directing_traffic", "jumping", "running",
               "soccer", "walking", "washwindow")
DATASETS = ("h36m", "cmu", "bvh")
FPS = {"h36m": 25.0, "cmu": 60.0}  # after keeping every second frame (module docstring)


@dataclass
class Sequence:
    name: str            # e.g. "S1/walking_1/even"
    action: str
    frames: np.ndarray   # (T, columns) at the data set's FPS, float64


def _find(path_without_ext):
    for ext in (".txt", ".txt.gz"):
        if os.path.isfile(path_without_ext + ext):
            return path_without_ext + ext
    return None


def h36m_root(data_dir):
    """The folder holding S1, S5, ...: accepts it, its parent `dataset/` or `h3.6m/dataset/`."""
    for cand in (data_dir, os.path.join(data_dir, "dataset"), os.path.join(data_dir, "h3.6m", "dataset")):
        if os.path.isdir(cand) and any(n.startswith("S") and n[1:].isdigit() for n in os.listdir(cand)):
            return cand
    raise PVREDError(f"{data_dir}: no Human3.6M data folder (expected S1, S5, ... subject folders, "
                     "or dataset/ or h3.6m/dataset/ holding them)")


def cmu_root(data_dir):
    """The folder holding train/ and test/: accepts it or its child `cmu_mocap/`."""
    for cand in (data_dir, os.path.join(data_dir, "cmu_mocap")):
        if os.path.isdir(os.path.join(cand, "train")) or os.path.isdir(os.path.join(cand, "test")):
            return cand
    raise PVREDError(f"{data_dir}: no CMU data folder (expected train/ or test/ folders, or cmu_mocap/ holding them)")


def h36m_file(data_dir, subject, action, subact):
    return _find(os.path.join(h36m_root(data_dir), f"S{subject}", f"{action}_{subact}"))


def cmu_files(data_dir, split, action):
    """Present files of one CMU action, sorted by their number."""
    folder = os.path.join(cmu_root(data_dir), split, action)
    if not os.path.isdir(folder):
        return []
    found = {}
    for name in os.listdir(folder):
        stem = name[:-7] if name.endswith(".txt.gz") else name[:-4] if name.endswith(".txt") else None
        if stem and stem.startswith(action + "_") and stem[len(action) + 1:].isdigit():
            found.setdefault(int(stem[len(action) + 1:]), os.path.join(folder, name))
    return [found[k] for k in sorted(found)]


def cache_dir():
    return os.environ.get("PVRED_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "pvred_blender"))


def load_clip_cached(path, n_columns):
    """clips.read_clip with a binary cache keyed by path, size and mtime (parsing text is slow)."""
    st = os.stat(path)
    key = hashlib.sha1(f"{os.path.abspath(path)}|{st.st_size}|{st.st_mtime_ns}|{n_columns}".encode()).hexdigest()
    cached = os.path.join(cache_dir(), key + ".npy")
    if os.path.isfile(cached):
        try:
            return np.load(cached, allow_pickle=False)
        except (OSError, ValueError):
            pass
    data = clips.read_clip(path, n_columns)
    try:
        os.makedirs(cache_dir(), exist_ok=True)
        # the process id keeps concurrent writers (torchrun ranks) apart; .npy stops np.save appending it
        with atomic_path(cached, suffix=f".{os.getpid()}.tmp.npy") as temporary:
            np.save(temporary, data)
    except OSError:
        pass  # a read-only home only costs speed
    return data


def _warn_missing(what):
    warnings.warn(f"skipping missing file {what}", stacklevel=3)


def load_h36m(data_dir, subjects, actions=H36M_ACTIONS, phases=(0,)):
    """25 fps sequences of the given subjects; phases (0,) = even frames, (0, 1) adds odd frames."""
    n_cols = skeletons.H36M.n_columns
    out = []
    for subject in subjects:
        for action in actions:
            for subact in (1, 2):
                path = h36m_file(data_dir, subject, action, subact)
                if path is None:
                    _warn_missing(f"S{subject}/{action}_{subact}")
                    continue
                raw = load_clip_cached(path, n_cols)
                for phase in phases:
                    out.append(Sequence(f"S{subject}/{action}_{subact}/{'even' if phase == 0 else 'odd'}",
                                        action, clips.downsample(raw, 2, phase)))
    if not out:
        raise PVREDError(f"{data_dir}: no Human3.6M files for subjects {', '.join('S%d' % s for s in subjects)}")
    return out


def cmu_split_files(data_dir, split, action):
    """Files of one action in a split. 'train' and 'validation' divide the training files: the
    highest-numbered file of each action is held out for validation, the others train."""
    if split == "test":
        return cmu_files(data_dir, "test", action)
    files = cmu_files(data_dir, "train", action)
    if split == "validation":
        return files[-1:] if len(files) > 1 else []
    if split == "train":
        return files[:-1] if len(files) > 1 else files
    if split == "train_all":
        return files
    raise PVREDError(f"unknown CMU split {split!r} (train, validation, train_all, test)")


def load_cmu(data_dir, split, actions=CMU_ACTIONS, phases=(0,)):
    n_cols = skeletons.CMU.n_columns
    out = []
    for action in actions:
        files = cmu_split_files(data_dir, split, action)
        if not files:
            _warn_missing(f"{split}/{action}/* (no file for this action)")
        for path in files:
            raw = load_clip_cached(path, n_cols)
            stem = os.path.basename(path).split(".")[0]
            for phase in phases:
                out.append(Sequence(f"{split}/{stem}/{'even' if phase == 0 else 'odd'}", action,
                                    clips.downsample(raw, 2, phase)))
    if not out:
        raise PVREDError(f"{data_dir}: no CMU files in split {split!r}")
    return out


def bvh_step(fps, target_fps=25.0):
    """Frames to skip so that a BVH file's rate comes near the models' 25 fps."""
    return max(1, int(round(fps / target_fps)))


def load_bvh(folder, units_to_meters=None):
    """Your own data: (skeleton, training sequences, validation sequences, fps) from a folder of
    BVH files sharing one skeleton. The last file (by name) is held out for validation when there
    are two or more; every phase of the frame-rate reduction is a sequence."""
    from . import bvh
    skel, files = bvh.load_bvh_dir(folder, units_to_meters)
    rates = {round(fps, 3) for _, _, fps in files}
    if len(rates) != 1:
        listed = ", ".join(map(str, sorted(rates)))
        raise PVREDError(f"{folder}: the BVH files have different frame rates ({listed} fps)")
    fps = files[0][2]
    step = bvh_step(fps)

    def sequences(chosen):
        return [Sequence(f"{name}/{phase}", os.path.splitext(name)[0], clips.downsample(clip, step, phase))
                for name, clip, _ in chosen for phase in range(step)]

    held_out = files[-1:] if len(files) > 1 else []
    if not held_out:
        warnings.warn(f"{folder}: one BVH file only, so it is also the validation file", stacklevel=2)
    train = files[:-1] if held_out else files
    return skel, sequences(train), sequences(held_out or files)[:1], fps / step


def save_converted(path, sequences):
    """Write sequences (of one skeleton, at its model's fps) as a converted data set file:
    "names" (a JSON list of "sequence name|action") and "clip_000", "clip_001", ... (float32), no
    pickle; written whole or not at all. experiments/convert_datasets.py makes them, load_converted
    reads them."""
    arrays = {f"clip_{i:03d}": np.asarray(s.frames, dtype=np.float32) for i, s in enumerate(sequences)}
    arrays["names"] = np.array(json.dumps([f"{s.name}|{s.action}" for s in sequences]))
    with atomic_path(path, suffix=".tmp.npz") as temporary:
        np.savez_compressed(temporary, **arrays)


def load_converted(path, skeleton):
    """Sequences of a converted data set file (save_converted), checked against the skeleton they
    must be in."""
    try:
        with np.load(path, allow_pickle=False) as z:
            names = json.loads(str(z["names"]))
            clips_ = [np.asarray(z[f"clip_{i:03d}"], dtype=np.float64) for i in range(len(names))]
    except (OSError, KeyError, ValueError) as err:
        raise PVREDError(f"{path}: not a converted data set file ({err})") from None
    out = []
    for name, frames in zip(names, clips_):
        seq_name, _, action = name.partition("|")
        if frames.ndim != 2 or frames.shape[1] != skeleton.n_columns:
            raise PVREDError(f"{path}: {seq_name} has shape {frames.shape}, expected (frames, {skeleton.n_columns}) "
                             f"for the {skeleton.name} skeleton")
        out.append(Sequence(f"{os.path.basename(path)}:{seq_name}", action, frames))
    return out


def gait_cycle_frames(frames, joint):
    """Frames between a walk's repeats (dataset-layout frames): the first autocorrelation peak of
    one joint's exp map after its first negative value (the docstring's frame-rate measurement)."""
    x = frames[:, 3 + 3 * joint: 6 + 3 * joint]
    x = x - x.mean(axis=0)
    ac = np.array([np.sum(x[:-lag] * x[lag:]) / (len(x) - lag) for lag in range(1, len(x) // 2)])
    first_negative = int(np.argmax(ac < 0))
    return 1 + first_negative + int(np.argmax(ac[first_negative:]))


def check_fraction(value, flag):
    """A share of each batch; the trainer calls this before reading any data, the samplers again
    for other callers."""
    if not 0.0 <= value <= 1.0:
        raise PVREDError(f"{flag} must be between 0 and 1, got {value}")


def check_still_fraction(value):
    check_fraction(value, "--still-fraction")


class WindowSampler:
    """Uniformly sampled training windows: every valid start of every sequence equally likely.

    Sequences are concatenated once, so a batch is one fancy-indexing gather.
    still_fraction (not in the paper): that share of every batch is drawn from the quarter of the
    windows with the least motion in frames still_from..window (the frames to predict), so that
    stopping and standing still weigh more; 0 = uniform, as the paper.
    """

    STILL_QUANTILE = 0.25

    def __init__(self, sequences, window, pose_columns, rng, still_fraction=0.0, still_from=1):
        self.window = window
        check_still_fraction(still_fraction)
        usable = [s for s in sequences if len(s.frames) >= window]
        if not usable:
            raise PVREDError(f"no sequence has the {window} frames a training window needs")
        self.data = np.concatenate([s.frames[:, pose_columns] for s in usable]).astype(np.float32)
        starts, offset = [], 0
        for s in usable:
            starts.append(offset + np.arange(len(s.frames) - window + 1))
            offset += len(s.frames)
        self.starts = np.concatenate(starts)
        self.rng = rng
        self.still_fraction = float(still_fraction)
        self.still_starts = self._least_moving(max(int(still_from), 1)) if self.still_fraction > 0 else None

    def _least_moving(self, first):
        """Starts of the STILL_QUANTILE of windows with the smallest summed |frame-to-frame change|
        into frames first..window-1 (the changes from frame first-1 on; none crosses a sequence
        boundary, since first >= 1 and every window lies inside one sequence)."""
        step = np.zeros(len(self.data))
        step[1:] = np.abs(np.diff(self.data, axis=0)).sum(axis=1)
        total = np.concatenate([[0.0], np.cumsum(step)])
        # step[f] is the change from frame f-1 to frame f; total[k] sums step[:k]
        motion = total[self.starts + self.window] - total[self.starts + first]
        keep = motion <= np.quantile(motion, self.STILL_QUANTILE)
        return self.starts[keep]

    def sample(self, batch_size):
        n_still = int(round(self.still_fraction * batch_size))
        idx = self.starts[self.rng.integers(0, len(self.starts), batch_size - n_still)]
        if n_still:
            idx = np.concatenate([idx, self.still_starts[self.rng.integers(0, len(self.still_starts), n_still)]])
        return self.data[idx[:, None] + np.arange(self.window)]


class MixedSampler:
    """Batches drawn from two samplers of the same window length: `fraction` of each from the second
    (--extra-data), the rest from the first (the data set's own windows)."""

    def __init__(self, first, second, fraction):
        check_fraction(fraction, "--extra-fraction")
        self.first, self.second, self.fraction = first, second, float(fraction)

    def sample(self, batch_size):
        n_second = int(round(self.fraction * batch_size))
        return np.concatenate([self.first.sample(batch_size - n_second), self.second.sample(n_second)])


def active_columns(sequences, pose_columns, threshold=1e-4):
    """Pose dimensions whose std over all training frames is >= threshold; the rest are always
    zero in the data (45 of the 96 Human3.6M pose columns) and must stay exactly zero in
    predictions: small non-zero values would change the Euler angles of the joint's other axes."""
    frames = np.concatenate([s.frames[:, pose_columns] for s in sequences])
    return frames.std(axis=0) >= threshold
