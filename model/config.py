"""Training configuration: defaults from the paper (Section V-B), every field overridable."""
import argparse
import inspect
from dataclasses import asdict, dataclass, fields

from pvred_blender.core.errors import PVREDError

from . import data


@dataclass
class TrainConfig:
    dataset: str = "h36m"            # h36m | cmu | bvh (set by --bvh-dir); h36m if not given
    data_dir: str = "../shared/data"  # the folder holding h3.6m/ and cmu_mocap/
    bvh_dir: str = None              # train on your own BVH files (one skeleton); the last file validates
    bvh_units: float = None          # metres per BVH unit (default: guessed from the skeleton's height)
    out: str = "pvred.npz"           # the exported model file (written at every validation)
    name: str = None                 # the model's name in Extend Motion's report (default: the skeleton's)
    hidden_size: int = 1024          # paper: 1024 for Human3.6M, 512 for CMU
    batch_size: int = 128            # windows per training step
    lr: float = 1e-4                 # paper: Adam, constant 1e-4
    lr_final: float = None           # if set: cosine decay from lr to lr_final over `iterations`
    iterations: int = 100000         # training steps in all (a --resume run goes on to this)
    observed: int = 50               # observed frames per window (the paper: 50, 2 s at 25 fps)
    observed_min: int = None         # if set: each batch observes a random length in [observed_min, observed]
                                     # (short clips; not in the paper, which always observes 50)
    predicted: int = 25              # predicted frames per window (the paper: 25, 1 s)
    predicted_long: int = None       # if set: every `long_every`-th batch predicts this many frames
    long_every: int = 2              # with --predicted-long: (mixed horizons keep 1 s accuracy while 4 s
                                     # rollouts stay stable)
    dropout: float = 0.2             # dropout on the GRU state before the output layer (Eq. 9), 0 to below 1
    weight_decay: float = 0.0        # decoupled (AdamW) weight decay; 0 = the paper's plain Adam
    clip_grad: float = None          # clip the global gradient norm (after backward, unlike the official code)
    velocity: bool = True            # VEL
    position: bool = True            # POS
    velocity_input_scale: float = 1.0   # train U_v / s: v enters as s * v (folded into the exported weights)
    velocity_output_scale: float = 1.0  # train [W, b] / s of Eq. 9 (folded likewise); see network.py
    qt: bool = True                  # QT: loss in quaternion space (Eq. 13)
    loss: str = None                 # qt_l1 | qt_l1_sign | expmap_l1 | expmap_l2 (default from qt)
    odd_frames: bool = True          # also train on the odd 25 fps phase (as the official code)
    still_fraction: float = 0.0      # share of each batch from the least-moving quarter of windows (not in the paper)
    mirror: bool = False             # also train on every sequence mirrored left to right (not in the paper)
    joint_offset_degrees: float = 0.0   # if > 0: constant per-joint rotation offsets up to this angle (not in paper;
    joint_offset_fraction: float = 0.5  # the calibration error of a foreign rig) on this share of each batch
    extra_data: str = None           # comma-separated .npz files of another data set's motion converted to this
                                     # one's skeleton (experiments/convert_datasets.py), also trained on (not in paper)
    extra_fraction: float = 0.5      # share of each batch drawn from --extra-data
    speeds: str = None               # comma-separated playback speeds, e.g. "0.8,1.25": each sequence (own
                                     # and --extra-data) is also trained on played at them (not in the paper)
    train_subjects: str = ",".join(str(s) for s in data.H36M_TRAIN_SUBJECTS)  # Human3.6M subjects to train on
    val_subject: int = data.H36M_VALIDATION_SUBJECT  # Human3.6M subject to validate on (S5 is held back)
    val_every: int = 500             # validate and export every this many steps
    val_windows: int = 8             # validation windows per action
    checkpoint: str = None           # optimizer + RNG state, for --resume (never commit it)
    checkpoint_every: int = 250      # save the checkpoint every this many steps
    resume: bool = False             # go on from --checkpoint where it stopped (from the start if none yet)
    init: str = None                 # warm start from an exported model file
    seed: int = 0                    # numpy and torch seeds (a run is repeatable at a fixed --threads)
    threads: int = 0                 # torch CPU threads (0 = torch's default)
    max_minutes: float = None        # stop (and export) after this wall-clock budget
    log: str = None                  # JSON lines: iteration, seconds, loss, validation
    float16: bool = False            # store the exported weights as float16
    keep_exports: bool = False       # also keep each validation-time export as OUT_it<N>.npz
    device: str = None               # cuda if available, else cpu

    def resolved_loss(self):
        return self.loss or ("qt_l1" if self.qt else "expmap_l1")


def field_comments():
    """{field: the comment beside it in TrainConfig (and its continuation lines)}: the --help text,
    so each setting is described once, where it is defined."""
    out, last = {}, None
    for line in inspect.getsource(TrainConfig).splitlines():
        code, _, comment = line.partition("#")
        name = code.split(":")[0].strip() if ":" in code else ""
        if name.isidentifier() and "=" in code:
            last = name
            out[name] = comment.strip()
        elif last and not code.strip() and comment:
            out[last] += " " + comment.strip()
        else:
            last = None
    return out


def parser():
    p = argparse.ArgumentParser(prog="python -m model.train", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                                description="Train PVRED on Human3.6M or CMU exp-map data, or on your own BVH files.")
    comments = field_comments()
    for f in fields(TrainConfig):
        flag = "--" + f.name.replace("_", "-")
        text = comments.get(f.name) or " "  # ArgumentDefaultsHelpFormatter shows the default after it
        default = None if f.name == "dataset" else f.default  # from_args: h36m, or bvh with --bvh-dir
        if f.type is bool or f.type == "bool":
            p.add_argument(flag, dest=f.name, action=argparse.BooleanOptionalAction, default=f.default, help=text)
        else:
            type_name = f.type if isinstance(f.type, str) else f.type.__name__
            typ = {"int": int, "float": float, "str": str}.get(type_name, str)
            p.add_argument(flag, dest=f.name, type=typ, default=default, help=text)
    return p


def from_args(argv=None):
    cfg = TrainConfig(**vars(parser().parse_args(argv)))
    if cfg.bvh_dir and cfg.dataset not in (None, "bvh"):
        raise PVREDError(f"--bvh-dir trains on BVH files, but --dataset says {cfg.dataset}: give one of them")
    if cfg.dataset == "bvh" and not cfg.bvh_dir:
        raise PVREDError("--dataset bvh needs --bvh-dir, the folder of BVH files to train on")
    cfg.dataset = "bvh" if cfg.bvh_dir else cfg.dataset or TrainConfig.dataset
    return cfg


def to_dict(cfg):
    return asdict(cfg)
