"""The standard motion-prediction evaluation protocol, as in the published Martinez and PVRED code.

Human3.6M (SRNN / Martinez seeds): per action a fresh RandomState(1234567890), 8 windows
alternating subactions 1 and 2, start idx = randint(16, T - 150) on the 25 fps (even-frame)
sequence; frames idx..idx+49 are observed (the 50th is the decoder's first input), idx+50..idx+74
are the targets. CMU (PVRED code): per action a fresh RandomState(1234567890), 80 windows of test
file 1, idx = randint(0, T - 75). Error: Euler-angle distance per frame averaged over windows,
reported at predicted frames 1, 3, 7, 9, 13, 24 (80 ... 1000 ms at 25 fps). Human3.6M tables use
the SRNN Euler convention; the CMU tables use the official evaluator's quaternion 'zyx' Euler.
"""
from dataclasses import dataclass

import numpy as np

from pvred_blender.core import rotations, skeletons
from pvred_blender.core.errors import PVREDError

from . import data

SEED = 1234567890
OBSERVED = 50
PREDICTED = 25
REPORT_MS = (80, 160, 320, 400, 560, 1000)
REPORT_FRAMES = tuple(int(round(ms / 40.0)) - 1 for ms in REPORT_MS)  # 1, 3, 7, 9, 13, 24 at 25 fps
FRAME_MS = 40  # milliseconds per frame at the protocol's 25 fps
H36M_WINDOWS = 8   # SRNN windows per Human3.6M action
CMU_WINDOWS = 80   # PVRED windows per CMU action
EULER_CONVENTIONS = ("srnn", "zyx")


@dataclass
class ActionWindows:
    action: str
    observed: np.ndarray   # (W, 50, columns)
    target: np.ndarray     # (W, 25, columns)
    starts: list           # [(file label, idx)]


def h36m_windows(data_dir, subject, action, n_windows=H36M_WINDOWS, n_predicted=PREDICTED):
    """SRNN windows of one action, or None when a subaction file is missing (seeds need both)."""
    seqs = {}
    for subact in (1, 2):
        path = data.h36m_file(data_dir, subject, action, subact)
        if path is None:
            return None
        raw = data.load_clip_cached(path, skeletons.H36M.n_columns)
        seqs[subact] = raw[::2]
    rng = np.random.RandomState(SEED)
    obs, tgt, starts = [], [], []
    for i in range(n_windows):
        subact = i % 2 + 1
        seq = seqs[subact]
        # prefix 50 + suffix 100 as in the published code, independent of n_predicted
        high = len(seq) - OBSERVED - 100
        if high <= 16:
            raise PVREDError(f"S{subject}/{action}_{subact}: {len(seq)} frames at 25 fps, "
                             "too short for the SRNN windows")
        idx = rng.randint(16, high)
        if idx + OBSERVED + n_predicted > len(seq):
            raise PVREDError(f"S{subject}/{action}_{subact}: too short for {n_predicted} predicted frames")
        obs.append(seq[idx:idx + OBSERVED])
        tgt.append(seq[idx + OBSERVED:idx + OBSERVED + n_predicted])
        starts.append((f"{subact}", int(idx)))
    return ActionWindows(action, np.stack(obs), np.stack(tgt), starts)


def cmu_windows(data_dir, split, action, n_windows=CMU_WINDOWS, n_predicted=PREDICTED):
    files = data.cmu_split_files(data_dir, split, action)
    if not files:
        return None
    seq = data.load_clip_cached(files[0], skeletons.CMU.n_columns)[::2]
    return sequence_windows(action, seq, files[0], n_windows, n_predicted)


def sequence_windows(action, seq, label, n_windows=CMU_WINDOWS, n_predicted=PREDICTED):
    """The PVRED CMU rule on one 25 fps sequence: a fresh RandomState(SEED), idx = randint(0, T - 75)."""
    total = OBSERVED + n_predicted
    if len(seq) < total:
        if n_predicted > PREDICTED:
            return None  # long horizons: an action whose file is too short is skipped
        raise PVREDError(f"{label}: {len(seq)} frames at the model's frame rate, fewer than the {total} a window "
                         f"needs ({OBSERVED} observed and {n_predicted} predicted)")
    rng = np.random.RandomState(SEED)
    obs, tgt, starts = [], [], []
    for _ in range(n_windows):
        # the published rule uses T - 75 whatever the horizon
        idx = rng.randint(0, len(seq) - OBSERVED - PREDICTED) if len(seq) > OBSERVED + PREDICTED else 0
        idx = min(idx, len(seq) - total)
        obs.append(seq[idx:idx + OBSERVED])
        tgt.append(seq[idx + OBSERVED:idx + total])
        starts.append(("1", int(idx)))
    return ActionWindows(action, np.stack(obs), np.stack(tgt), starts)


def euler_error(pred, gt, convention="srnn", wrap=False):
    """Mean over windows of the per-frame Euler distance; pred, gt (W, T, columns) exp maps.

    wrap: not the protocol; each angle difference is taken in (-pi, pi], so that an angle that
    crosses +-pi (3.14 against -3.14) counts as a small error rather than ~2 pi. For diagnosis only.

    srnn: SRNN Euler of every joint triplet, root position and global rotation (columns 0:6)
    zeroed, only columns whose std over the window's ground-truth frames exceeds 1e-4.
    zyx: the official PVRED evaluator (quaternion 'zyx' Euler), columns 6: only, no std filter.
    """
    pred = np.asarray(pred, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    if pred.shape != gt.shape:
        raise PVREDError(f"prediction shape {pred.shape} differs from ground truth {gt.shape}")
    W, T, C = gt.shape
    trip_p = pred[..., 3:].reshape(W, T, -1, 3)
    trip_g = gt[..., 3:].reshape(W, T, -1, 3)
    if convention == "srnn":
        ep = np.concatenate([np.zeros((W, T, 3)), rotations.expmap_to_euler_srnn(trip_p).reshape(W, T, -1)], -1)
        eg = np.concatenate([np.zeros((W, T, 3)), rotations.expmap_to_euler_srnn(trip_g).reshape(W, T, -1)], -1)
        ep[..., :6] = 0.0
        eg[..., :6] = 0.0
        errors = np.empty((W, T))
        for w in range(W):
            keep = np.std(eg[w], axis=0) > 1e-4
            errors[w] = np.sqrt(np.sum(_angle_difference(eg[w][:, keep], ep[w][:, keep], wrap) ** 2, axis=-1))
    elif convention == "zyx":
        ep = rotations.expmap_to_euler_zyx(trip_p[:, :, 1:]).reshape(W, T, -1)
        eg = rotations.expmap_to_euler_zyx(trip_g[:, :, 1:]).reshape(W, T, -1)
        errors = np.sqrt(np.sum(_angle_difference(eg, ep, wrap) ** 2, axis=-1))
    else:
        raise PVREDError(f"unknown Euler convention {convention!r} ({', '.join(EULER_CONVENTIONS)})")
    return errors.mean(axis=0)


def _angle_difference(a, b, wrap):
    d = a - b
    return (d + np.pi) % (2 * np.pi) - np.pi if wrap else d


def report_columns(n_predicted=PREDICTED, horizon=True):
    """(milliseconds, 0-based predicted frames) of the columns reported for n_predicted frames:
    the standard 80 ... 1000 ms that the horizon reaches and, with `horizon`, the last predicted
    frame when the horizon is longer than the standard 25 frames (e.g. 4000 ms for 100)."""
    columns = [(ms, frame) for ms, frame in zip(REPORT_MS, REPORT_FRAMES) if frame < n_predicted]
    if horizon and n_predicted > PREDICTED:
        columns.append((FRAME_MS * n_predicted, n_predicted - 1))
    return [ms for ms, _ in columns], [frame for _, frame in columns]


def at_report_frames(curve, frames=None):
    """Entries of a per-frame error curve at the given frames (default: the standard
    80/160/320/400/560/1000 ms frames that the curve reaches), as floats."""
    if frames is None:
        frames = report_columns(len(curve), horizon=False)[1]
    return [float(curve[f]) for f in frames]


def baseline_predictor(name):
    """predict(observed, n_future) of one baseline, the signature evaluate_predictor takes."""
    def predict(observed, n_future):
        return baseline_predict(name, observed, n_future)
    return predict


def baseline_predict(name, observed, n_future):
    """zero_velocity: repeat the last observed frame; moving_average_2: mean of the last two."""
    if name == "zero_velocity":
        last = observed[:, -1:]
    elif name == "moving_average_2":
        last = observed[:, -2:].mean(axis=1, keepdims=True)
    else:
        raise PVREDError(f"unknown baseline {name!r} (zero_velocity, moving_average_2)")
    return np.repeat(last, n_future, axis=1)


BASELINES = ("zero_velocity", "moving_average_2")


def collect_windows(dataset, data_dir, subject=None, split=None, n_windows=None, n_predicted=PREDICTED,
                    actions=None):
    """{action: ActionWindows} and the list of skipped actions for one evaluation set."""
    if dataset == "h36m":
        subject = data.H36M_TEST_SUBJECT if subject is None else subject
        actions = actions or data.H36M_ACTIONS
    elif dataset == "cmu":
        actions = actions or data.CMU_ACTIONS
    else:
        raise PVREDError(f"unknown dataset {dataset!r} ({', '.join(data.DATASETS)})")
    out, skipped = {}, []
    for action in actions:
        if dataset == "h36m":
            w = h36m_windows(data_dir, subject, action, n_windows or H36M_WINDOWS, n_predicted)
        else:
            w = cmu_windows(data_dir, split or "test", action, n_windows or CMU_WINDOWS, n_predicted)
        if w is None:
            skipped.append(action)
        else:
            out[action] = w
    return out, skipped


def observing_last(predict, n_observed):
    """predict seeing only the last n_observed frames of each window (all of them for None): how a
    short clip is scored (not the protocol, which observes 50)."""
    if n_observed is None:
        return predict
    if n_observed < 2:
        raise PVREDError(f"--observed must be at least 2, got {n_observed}")

    def predict_from_last(observed, n_future):
        return predict(observed[..., -n_observed:, :], n_future)
    return predict_from_last


def evaluate_predictor(predict, windows, convention="srnn", n_predicted=PREDICTED):
    """predict(observed (W, 50, columns), n) -> (W, n, columns). Returns {action: curve}, preds."""
    curves, preds = {}, {}
    for action, w in windows.items():
        p = predict(w.observed, n_predicted)
        curves[action] = euler_error(p, w.target, convention)
        preds[action] = p
    return curves, preds
