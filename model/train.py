"""Train PVRED: python -m model.train --dataset h36m --data-dir ../shared/data --out h36m.npz

Adam on uniformly sampled windows (50 observed + 25 future frames), validation on the held-out
subject/files with the standard protocol, checkpoints (--checkpoint, --resume), warm start from
an exported model (--init). Under `torchrun --nproc_per_node N` it uses DistributedDataParallel
(gloo on CPU, nccl on CUDA); every rank samples its own windows, rank 0 validates and exports.
"""
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from pvred_blender.core import modelfile, skeletons
from pvred_blender.core.atomic import atomic_path
from pvred_blender.core.errors import PVREDError

from . import augment, data, protocol
from . import config as config_mod
from .export import data_names, export, module_from_model, torch_predictor
from .losses import get_loss
from .network import PVRED
from .tables import render_table


def learning_rate(cfg, iteration):
    if cfg.lr_final is None:
        return cfg.lr
    frac = min(iteration / max(cfg.iterations, 1), 1.0)
    return cfg.lr_final + 0.5 * (cfg.lr - cfg.lr_final) * (1.0 + math.cos(math.pi * frac))


def observed_length(cfg, rng):
    """Frames this batch observes: the configured length, or one drawn uniformly from
    [observed_min, observed] (the window's last observed frame stays where it is)."""
    if cfg.observed_min is None:
        return cfg.observed
    return int(rng.integers(cfg.observed_min, cfg.observed + 1))


def check_observed_min(cfg):
    if cfg.observed_min is not None and not 2 <= cfg.observed_min <= cfg.observed:
        raise PVREDError(f"--observed-min must be between 2 and --observed ({cfg.observed}), "
                         f"got {cfg.observed_min}")


def load_training_data(cfg):
    """(training sequences, skeleton, fps, held-out sequences of a BVH folder or None)."""
    phases = (0, 1) if cfg.odd_frames else (0,)
    if cfg.dataset == "bvh":
        skel, train, held_out, fps = data.load_bvh(cfg.bvh_dir, cfg.bvh_units)
        return train, skel, fps, held_out
    if cfg.dataset == "h36m":
        subjects = [int(s) for s in str(cfg.train_subjects).split(",") if s.strip()]
        if cfg.val_subject in subjects:
            print(f"warning: validation subject S{cfg.val_subject} is also a training subject", file=sys.stderr)
        return data.load_h36m(cfg.data_dir, subjects, phases=phases), skeletons.H36M, data.FPS["h36m"], None
    if cfg.dataset == "cmu":
        return data.load_cmu(cfg.data_dir, "train", phases=phases), skeletons.CMU, data.FPS["cmu"], None
    raise PVREDError(f"unknown dataset {cfg.dataset!r} ({', '.join(data.DATASETS)})")


def validation_windows(cfg, held_out=None):
    if cfg.dataset == "bvh":
        seq = held_out[0]
        w = protocol.sequence_windows(seq.action, seq.frames, seq.name, n_windows=cfg.val_windows)
        return {seq.action: w}, "zyx"
    if cfg.dataset == "h36m":
        windows, _ = protocol.collect_windows("h36m", cfg.data_dir, subject=cfg.val_subject, n_windows=cfg.val_windows)
        return windows, "srnn"
    windows, _ = protocol.collect_windows("cmu", cfg.data_dir, split="validation", n_windows=protocol.CMU_WINDOWS)
    return windows, "zyx"


def validate(net, windows, convention, columns, device):
    curves, _ = protocol.evaluate_predictor(torch_predictor(net, columns, device), windows, convention)
    table = {a: protocol.at_report_frames(c) for a, c in curves.items()}
    table["average"] = np.mean([table[a] for a in curves], axis=0).tolist()
    return table


def format_table(table):
    return render_table(table, protocol.REPORT_MS, corner="ms", label_width=16)


@dataclass
class TrainingRun:
    """What the training loop, the checkpoints and the exports share."""
    cfg: config_mod.TrainConfig
    world: int
    rank: int
    device: torch.device
    rng: np.random.Generator
    sequences: list
    skeleton: skeletons.Skeleton
    fps: float
    held_out: list
    sampler: data.WindowSampler
    net: PVRED
    model: torch.nn.Module               # net, or its DistributedDataParallel wrapper
    optimizer: torch.optim.Optimizer
    loss_fn: object
    init_info: dict = None               # the --init model's file name, iterations and seconds
    start_iteration: int = 0
    elapsed_before: float = 0.0          # seconds of training before a --resume
    loss_avg: float = None               # the smoothed training loss (logged; kept across --resume)
    history: list = field(default_factory=list)
    val_windows: dict = None             # rank 0 only
    convention: str = None
    command: str = ""
    mask: np.ndarray = None              # the pose columns that are not always zero


def extra_data_files(cfg):
    return [p.strip() for p in (cfg.extra_data or "").split(",") if p.strip()]


POSITIVE_WHOLE = ("hidden_size", "batch_size", "iterations", "predicted", "val_every", "val_windows",
                  "checkpoint_every", "long_every")
POSITIVE_IF_SET = ("lr_final", "clip_grad", "bvh_units", "predicted_long")
# 0 allowed: lr 0 keeps the weights (a warm start checked as it is), max_minutes 0 stops after one step
AT_LEAST_ZERO_IF_SET = ("lr", "weight_decay", "max_minutes")


def check_arguments(cfg):
    """Bad numbers, names and output paths end the run in one line before any data is read."""
    for name in POSITIVE_WHOLE:
        if getattr(cfg, name) < 1:
            raise PVREDError(f"--{name.replace('_', '-')} must be at least 1, got {getattr(cfg, name)}")
    if cfg.observed < 2:
        raise PVREDError(f"--observed must be at least 2, got {cfg.observed}")
    for name in POSITIVE_IF_SET:
        value = getattr(cfg, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise PVREDError(f"--{name.replace('_', '-')} must be a positive number, got {value}")
    for name in AT_LEAST_ZERO_IF_SET:
        value = getattr(cfg, name)
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise PVREDError(f"--{name.replace('_', '-')} must be 0 or a positive number, got {value}")
    if not 0 <= cfg.dropout < 1:
        raise PVREDError(f"--dropout must be from 0 to below 1, got {cfg.dropout}")
    get_loss(cfg.resolved_loss())  # an unknown loss name, in one line
    for flag, path in (("--out", cfg.out), ("--checkpoint", cfg.checkpoint), ("--log", cfg.log)):
        folder = os.path.dirname(os.path.abspath(path)) if path else None
        if folder and not os.path.isdir(folder):
            raise PVREDError(f"{flag} {path}: there is no folder {folder} to write it in (make it first)")
    if cfg.resume and cfg.checkpoint and not os.path.isfile(cfg.checkpoint):
        print(f"note: --resume, but there is no checkpoint {cfg.checkpoint} yet: starting from the beginning",
              file=sys.stderr)
    data.check_still_fraction(cfg.still_fraction)
    if not 0 <= cfg.joint_offset_degrees <= 180:
        raise PVREDError(f"--joint-offset-degrees must be between 0 and 180, got {cfg.joint_offset_degrees}")
    if not 0 <= cfg.joint_offset_fraction <= 1:
        raise PVREDError(f"--joint-offset-fraction must be between 0 and 1, got {cfg.joint_offset_fraction}")
    check_observed_min(cfg)
    data.check_fraction(cfg.extra_fraction, "--extra-fraction")
    augment.check_speeds(cfg.speeds)
    for path in extra_data_files(cfg):
        if not os.path.isfile(path):
            raise PVREDError(f"--extra-data: no file {path}")


def setup_distributed(cfg):
    """(world size, rank, device); under torchrun also joins the process group."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    device = torch.device(cfg.device or ("cuda" if torch.cuda.is_available() else "cpu"))
    if world > 1:
        import torch.distributed as dist
        backend = "nccl" if device.type == "cuda" else "gloo"
        if device.type == "cuda":
            device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
            torch.cuda.set_device(device)
        dist.init_process_group(backend)
    return world, rank, device


def build_network(cfg, columns, mask):
    return PVRED(len(columns), cfg.hidden_size, cfg.velocity, cfg.position, cfg.dropout, cfg.observed, mask,
                 cfg.velocity_input_scale, cfg.velocity_output_scale)


def warm_start(cfg, net, mask):
    """Load the --init model's weights into net; returns what the metadata records of it."""
    src = modelfile.load_model(cfg.init)
    loaded = module_from_model(src, cfg.dropout)
    if loaded.config() | {"dropout": cfg.dropout} != net.config() | {"dropout": cfg.dropout}:
        raise PVREDError(f"{cfg.init}: its network {loaded.config()} differs from the requested {net.config()}")
    net.load_paper_state_dict(loaded.state_dict())
    net.active_mask.copy_(torch.as_tensor(mask, dtype=torch.float32))
    return {"file": os.path.basename(cfg.init), "iterations": src.meta["training"].get("iterations_total", 0),
            "seconds": src.meta["training"].get("seconds_total", 0.0), "data": src.meta.get("data", [])}


def wrap_for_devices(net, world, device):
    """net on its device, and the module the loop calls (DistributedDataParallel under torchrun)."""
    net.to(device)
    if world == 1:
        return net
    from torch.nn.parallel import DistributedDataParallel
    return DistributedDataParallel(net, device_ids=[device.index] if device.type == "cuda" else None)


def load_checkpoint(run):
    """Continue a --resume run where its checkpoint stopped (weights, optimizer, RNGs, history)."""
    cfg = run.cfg
    ck = torch.load(cfg.checkpoint, map_location=run.device, weights_only=True)  # tensors and plain data: no pickle
    made = ck.get("config", {})
    for key in ("dataset", "hidden_size", "velocity", "position"):
        if key in made and made[key] != getattr(cfg, key):
            raise PVREDError(f"{cfg.checkpoint}: made by a run with --{key.replace('_', '-')} {made[key]}, this one "
                             f"asks for {getattr(cfg, key)}: resume with the same settings, or give another "
                             f"--checkpoint")
    try:
        run.net.load_state_dict(ck["model"])
    except RuntimeError as err:  # a checkpoint older than its recorded config, or another network
        raise PVREDError(f"{cfg.checkpoint}: its network does not fit this run's "
                         f"({str(err).splitlines()[0]})") from None
    if ck["iteration"] >= cfg.iterations:
        raise PVREDError(f"{cfg.checkpoint} is at iteration {ck['iteration']}, at or past --iterations "
                         f"{cfg.iterations}: nothing left to train (raise --iterations to go on)")
    run.optimizer.load_state_dict(ck["optimizer"])
    run.loss_avg = ck.get("loss_avg")
    run.start_iteration, run.elapsed_before, run.history = ck["iteration"], ck["seconds"], ck["history"]
    run.rng.bit_generator.state = ck["numpy_rng"]
    torch.set_rng_state(ck["torch_rng"])
    run.init_info = ck.get("init_info", run.init_info)
    print(f"resumed from {cfg.checkpoint} at iteration {run.start_iteration}", file=sys.stderr)


def save_checkpoint(run, iteration, seconds):
    if run.rank != 0 or not run.cfg.checkpoint:
        return
    state = {"model": run.net.state_dict(), "optimizer": run.optimizer.state_dict(), "iteration": iteration,
             "seconds": seconds, "history": run.history, "numpy_rng": run.rng.bit_generator.state,
             "torch_rng": torch.get_rng_state(), "init_info": run.init_info, "config": config_mod.to_dict(run.cfg),
             "loss_avg": run.loss_avg}
    with atomic_path(run.cfg.checkpoint) as temporary:
        torch.save(state, temporary)


def training_metadata(run, iteration, seconds):
    """The model file's "training" record: the command, the data, the clock and the curve so far."""
    cfg, init = run.cfg, run.init_info
    prior_iterations, prior_seconds = (init["iterations"], init["seconds"]) if init else (0, 0.0)
    curve = [{k: e[k] for k in ("iteration", "seconds")} | {"average": e["validation"]["average"]}
             for e in run.history]
    return {"command": run.command, "config": config_mod.to_dict(cfg), "device": str(run.device),
            "world_size": run.world, "iterations": iteration, "seconds": round(seconds, 1),
            "iterations_total": prior_iterations + iteration, "seconds_total": round(prior_seconds + seconds, 1),
            "init": init, "data": describe_data(cfg, run.sequences), "curve": curve}


def validate_and_export(run, iteration, seconds, loss_value):
    cfg = run.cfg
    table = validate(run.net, run.val_windows, run.convention, run.skeleton.pose_columns, run.device)
    entry = {"iteration": iteration, "seconds": round(seconds, 1), "loss": loss_value, "validation": table}
    run.history.append(entry)
    print(f"\niteration {iteration}, {seconds / 60:.1f} min, loss {loss_value:.4f}, validation"
          f" ({validation_set(cfg, run.held_out)}, {run.convention} Euler):\n"
          + format_table(table), file=sys.stderr, flush=True)
    if cfg.log:
        with open(cfg.log, "a") as f:
            f.write(json.dumps(entry) + "\n")
    training = training_metadata(run, iteration, seconds)
    validation = {"set": validation_set(cfg, run.held_out), "euler": run.convention, "ms": list(protocol.REPORT_MS),
                  "windows": protocol.CMU_WINDOWS if cfg.dataset == "cmu" else cfg.val_windows, "errors": table}
    export_model(run, cfg.out, training, validation)
    if cfg.keep_exports:
        stem = cfg.out[:-4] if cfg.out.endswith(".npz") else cfg.out
        export_model(run, f"{stem}_it{iteration}.npz", training, validation)


def export_model(run, path, training, validation):
    cfg = run.cfg
    name = cfg.name or (run.skeleton.name if cfg.dataset == "bvh" else cfg.dataset)
    data = data_names(cfg.dataset, cfg.extra_data, cfg.bvh_dir, (run.init_info or {}).get("data", ()))
    export(run.net, path, run.skeleton, cfg.qt, cfg.observed, cfg.predicted, training, validation, cfg.float16,
           name=name, fps=run.fps, observed_min=cfg.observed_min, data=data)


def train_step(run, iteration):
    """One Adam(W) step on a fresh batch; returns the loss."""
    cfg = run.cfg
    for group in run.optimizer.param_groups:
        group["lr"] = learning_rate(cfg, iteration)
    long_batch = cfg.predicted_long and iteration % cfg.long_every == cfg.long_every - 1
    n_pred = cfg.predicted_long if long_batch else cfg.predicted
    windows = run.sampler.sample(cfg.batch_size)
    n_obs = observed_length(cfg, run.rng)  # drawn after the batch: the order of draws fixes the stream
    if cfg.joint_offset_degrees > 0:  # drawn last, so runs without it keep their stream
        windows = augment.offset_joints(windows, run.skeleton, run.mask, cfg.joint_offset_degrees,
                                        cfg.joint_offset_fraction, run.rng)
    batch = torch.from_numpy(windows).to(run.device)
    pred = run.model(batch[:, cfg.observed - n_obs:cfg.observed], n_pred)
    loss = run.loss_fn(pred, batch[:, cfg.observed:cfg.observed + n_pred])
    run.optimizer.zero_grad(set_to_none=True)
    loss.backward()
    if cfg.clip_grad:
        torch.nn.utils.clip_grad_norm_(run.net.parameters(), cfg.clip_grad)
    run.optimizer.step()
    return loss.item()


def out_of_time(run, seconds):
    """Whether the --max-minutes budget is spent; every rank must stop at the same iteration."""
    cfg = run.cfg
    spent = cfg.max_minutes is not None and seconds - run.elapsed_before >= 60 * cfg.max_minutes
    if run.world > 1 and cfg.max_minutes is not None:
        flag = torch.tensor([float(spent)], device=run.device)
        torch.distributed.all_reduce(flag, op=torch.distributed.ReduceOp.MAX)
        spent = bool(flag.item())
    return spent


def train_loop(run):
    from tqdm import tqdm
    cfg = run.cfg
    t0 = time.time() - run.elapsed_before
    bar = tqdm(range(run.start_iteration, cfg.iterations), initial=run.start_iteration, total=cfg.iterations,
               disable=run.rank != 0, dynamic_ncols=True, mininterval=5.0, file=sys.stderr)
    for it in bar:
        loss_value = train_step(run, it)
        # the smoothed loss goes into the checkpoint too, so a resumed run's curve carries on
        run.loss_avg = loss_avg = loss_value if run.loss_avg is None else 0.98 * run.loss_avg + 0.02 * loss_value
        bar.set_postfix(loss=f"{loss_avg:.4f}", lr=f"{learning_rate(cfg, it):.1e}", refresh=False)
        done = it + 1
        seconds = time.time() - t0
        stop = out_of_time(run, seconds)
        last = done == cfg.iterations or stop
        if run.rank == 0 and (done % cfg.val_every == 0 or last):
            validate_and_export(run, done, seconds, loss_avg)
        if done % cfg.checkpoint_every == 0 or last:
            save_checkpoint(run, done, seconds)
        if stop:
            print(f"stopping after {cfg.max_minutes} minutes at iteration {done}", file=sys.stderr)
            break
    bar.close()


def start_run(cfg, argv):
    """Data, network, optimizer and (with --resume) the checkpoint's state, in the order that
    fixes the random streams: seeds, data, network initialisation, warm start, checkpoint."""
    world, rank, device = setup_distributed(cfg)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed + rank)
    rng = np.random.default_rng(cfg.seed + rank)
    sequences, skel, fps, held_out = load_training_data(cfg)
    if cfg.mirror:
        sequences = augment.with_mirrored(sequences, skel)
    extra = [s for path in extra_data_files(cfg) for s in data.load_converted(path, skel)]
    speeds = augment.check_speeds(cfg.speeds)
    if speeds:
        sequences, extra = augment.with_speeds(sequences, speeds), augment.with_speeds(extra, speeds)
    mask = data.active_columns(sequences + extra, skel.pose_columns)
    longest = max(cfg.predicted, cfg.predicted_long or 0)
    sampler = data.WindowSampler(sequences, cfg.observed + longest, skel.pose_columns, rng, cfg.still_fraction,
                                 cfg.observed)
    if extra:
        sampler = data.MixedSampler(sampler, data.WindowSampler(extra, cfg.observed + longest, skel.pose_columns, rng),
                                    cfg.extra_fraction)
        sequences = sequences + extra
    net = build_network(cfg, skel.pose_columns, mask)
    init_info = warm_start(cfg, net, mask) if cfg.init else None
    model = wrap_for_devices(net, world, device)
    # AdamW with weight_decay 0 takes exactly Adam's steps, so the paper's default is unchanged.
    optimizer = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    loss_fn = get_loss(cfg.resolved_loss())
    command = "python -m model.train " + " ".join(sys.argv[1:] if argv is None else argv)
    run = TrainingRun(cfg, world, rank, device, rng, sequences, skel, fps, held_out, sampler, net, model, optimizer,
                      loss_fn, init_info, command=command, mask=mask)
    if cfg.resume and cfg.checkpoint and os.path.isfile(cfg.checkpoint):
        load_checkpoint(run)
    if rank == 0:
        run.val_windows, run.convention = validation_windows(cfg, held_out)
    return run


def main(argv=None):
    cfg = config_mod.from_args(argv)
    check_arguments(cfg)
    run = start_run(cfg, argv)
    train_loop(run)
    if run.world > 1:
        torch.distributed.barrier()  # rank 0 may still be validating; tearing down early aborts gloo
        torch.distributed.destroy_process_group()
    return 0


def validation_set(cfg, held_out=None):
    if cfg.dataset == "h36m":
        return f"S{cfg.val_subject}"
    if cfg.dataset == "bvh":
        return f"BVH file {held_out[0].name.split('/')[0]}"
    return "CMU validation files (highest-numbered training file per action)"


def describe_data(cfg, sequences):
    augmented = ", and each mirrored left to right" if cfg.mirror else ""
    speeds = augment.check_speeds(cfg.speeds)
    if speeds:
        augmented += ", and each also played at speeds " + augment.speeds_label(speeds)
    if cfg.dataset == "bvh":
        desc = f"BVH files of {os.path.abspath(cfg.bvh_dir)} except the validation file"
    else:
        desc = (f"Human3.6M subjects {cfg.train_subjects}" if cfg.dataset == "h36m" else
                "CMU mocap training files except the highest-numbered file of each action")
        fps = data.FPS[cfg.dataset]
        desc += f", even and odd {fps:g} fps phases" if cfg.odd_frames else f", even {fps:g} fps phase"
    if extra_data_files(cfg):
        desc += (f"; {cfg.extra_fraction:g} of each batch from converted motion "
                 + ", ".join(os.path.basename(p) for p in extra_data_files(cfg)))
    return {"description": desc + augmented,
            "sequences": len(sequences), "frames": int(sum(len(s.frames) for s in sequences))}


if __name__ == "__main__":
    from .cli import main_entry
    main_entry(main)
