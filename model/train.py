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

import numpy as np
import torch

from pvred_blender.core import modelfile, skeletons
from pvred_blender.core.errors import PVREDError

from . import config as config_mod
from . import augment, data, protocol
from .export import export, module_from_model, torch_predictor
from .losses import get_loss
from .network import PVRED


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
        raise PVREDError(f"--observed-min must be between 2 and --observed ({cfg.observed}), got {cfg.observed_min}")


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
        return data.load_h36m(cfg.data_dir, subjects, phases=phases), skeletons.H36M, 25.0, None
    if cfg.dataset == "cmu":
        return data.load_cmu(cfg.data_dir, "train", phases=phases), skeletons.CMU, 25.0, None
    raise PVREDError(f"unknown dataset {cfg.dataset!r} ({', '.join(data.DATASETS)})")


def validation_windows(cfg, held_out=None):
    if cfg.dataset == "bvh":
        seq = held_out[0]
        w = protocol.sequence_windows(seq.action, seq.frames, seq.name, n_windows=cfg.val_windows)
        return {seq.action: w}, "zyx"
    if cfg.dataset == "h36m":
        return protocol.collect_windows("h36m", cfg.data_dir, subject=cfg.val_subject, n_windows=cfg.val_windows)[0], "srnn"
    return protocol.collect_windows("cmu", cfg.data_dir, split="validation", n_windows=80)[0], "zyx"


def validate(net, windows, convention, columns, device):
    curves, _ = protocol.evaluate_predictor(torch_predictor(net, columns, device), windows, convention)
    table = {a: protocol.at_report_frames(c) for a, c in curves.items()}
    table["average"] = np.mean([table[a] for a in curves], axis=0).tolist()
    return table


def format_table(table):
    lines = [f"{'ms':<16}" + "".join(f"{ms:>7}" for ms in protocol.REPORT_MS)]
    for a, row in table.items():
        lines.append(f"{a:<16}" + "".join(f"{v:7.3f}" for v in row))
    return "\n".join(lines)


def main(argv=None):
    cfg = config_mod.from_args(argv)
    if not (cfg.weight_decay >= 0 and math.isfinite(cfg.weight_decay)):  # before any data is read
        raise PVREDError(f"--weight-decay must be 0 or a positive number, got {cfg.weight_decay}")
    data.check_still_fraction(cfg.still_fraction)
    check_observed_min(cfg)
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
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed + rank)
    rng = np.random.default_rng(cfg.seed + rank)

    sequences, skel, fps, held_out = load_training_data(cfg)
    if cfg.mirror:
        sequences = augment.with_mirrored(sequences, skel)
    cols = skel.pose_columns
    mask = data.active_columns(sequences, cols)
    longest = max(cfg.predicted, cfg.predicted_long or 0)
    sampler = data.WindowSampler(sequences, cfg.observed + longest, cols, rng, cfg.still_fraction, cfg.observed)
    net = PVRED(len(cols), cfg.hidden_size, cfg.velocity, cfg.position, cfg.dropout, cfg.observed, mask,
                cfg.velocity_input_scale, cfg.velocity_output_scale)
    init_info = None
    if cfg.init:
        src = modelfile.load_model(cfg.init)
        loaded = module_from_model(src, cfg.dropout)
        if loaded.config() | {"dropout": cfg.dropout} != net.config() | {"dropout": cfg.dropout}:
            raise PVREDError(f"{cfg.init}: its network {loaded.config()} differs from the requested {net.config()}")
        net.load_paper_state_dict(loaded.state_dict())
        net.active_mask.copy_(torch.as_tensor(mask, dtype=torch.float32))
        init_info = {"file": os.path.basename(cfg.init), "iterations": src.meta["training"].get("iterations_total", 0),
                     "seconds": src.meta["training"].get("seconds_total", 0.0)}
    net.to(device)
    model = net
    if world > 1:
        from torch.nn.parallel import DistributedDataParallel
        model = DistributedDataParallel(net, device_ids=[device.index] if device.type == "cuda" else None)
    # AdamW with weight_decay 0 takes exactly Adam's steps, so the paper's default is unchanged.
    optimizer = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    loss_fn = get_loss(cfg.resolved_loss())

    start_iter, elapsed_before, history = 0, 0.0, []
    if cfg.resume and cfg.checkpoint and os.path.isfile(cfg.checkpoint):
        ck = torch.load(cfg.checkpoint, map_location=device, weights_only=False)
        net.load_state_dict(ck["model"])
        optimizer.load_state_dict(ck["optimizer"])
        start_iter, elapsed_before, history = ck["iteration"], ck["seconds"], ck["history"]
        rng.bit_generator.state = ck["numpy_rng"]
        torch.set_rng_state(ck["torch_rng"])
        init_info = ck.get("init_info", init_info)
        print(f"resumed from {cfg.checkpoint} at iteration {start_iter}", file=sys.stderr)
    prior_iters = init_info["iterations"] if init_info else 0
    prior_secs = init_info["seconds"] if init_info else 0.0

    val_windows, convention = validation_windows(cfg, held_out) if rank == 0 else (None, None)
    command = "python -m model.train " + " ".join(sys.argv[1:] if argv is None else argv)

    def save_checkpoint(iteration, seconds):
        if rank != 0 or not cfg.checkpoint:
            return
        tmp = cfg.checkpoint + ".tmp"
        torch.save({"model": net.state_dict(), "optimizer": optimizer.state_dict(), "iteration": iteration,
                    "seconds": seconds, "history": history, "numpy_rng": rng.bit_generator.state,
                    "torch_rng": torch.get_rng_state(), "init_info": init_info, "config": config_mod.to_dict(cfg)}, tmp)
        os.replace(tmp, cfg.checkpoint)

    def validate_and_export(iteration, seconds, loss_value):
        table = validate(net, val_windows, convention, cols, device)
        entry = {"iteration": iteration, "seconds": round(seconds, 1), "loss": loss_value, "validation": table}
        history.append(entry)
        print(f"\niteration {iteration}, {seconds / 60:.1f} min, loss {loss_value:.4f}, validation"
              f" ({validation_set(cfg, held_out)}, {convention} Euler):\n"
              + format_table(table), file=sys.stderr, flush=True)
        if cfg.log:
            with open(cfg.log, "a") as f:
                f.write(json.dumps(entry) + "\n")
        training = {"command": command, "config": config_mod.to_dict(cfg), "device": str(device), "world_size": world,
                    "iterations": iteration, "seconds": round(seconds, 1),
                    "iterations_total": prior_iters + iteration, "seconds_total": round(prior_secs + seconds, 1),
                    "init": init_info, "data": describe_data(cfg, sequences),
                    "curve": [{k: e[k] for k in ("iteration", "seconds")} | {"average": e["validation"]["average"]} for e in history]}
        validation = {"set": validation_set(cfg, held_out), "euler": convention, "ms": list(protocol.REPORT_MS),
                      "windows": 80 if cfg.dataset == "cmu" else cfg.val_windows, "errors": table}
        name = skel.name if cfg.dataset == "bvh" else cfg.dataset
        export(net, cfg.out, skel, cfg.qt, cfg.observed, cfg.predicted, training, validation, cfg.float16, name=name, fps=fps,
               observed_min=cfg.observed_min)
        if cfg.keep_exports:
            stem = cfg.out[:-4] if cfg.out.endswith(".npz") else cfg.out
            export(net, f"{stem}_it{iteration}.npz", skel, cfg.qt, cfg.observed, cfg.predicted, training, validation,
                   cfg.float16, name=name, fps=fps, observed_min=cfg.observed_min)

    from tqdm import tqdm
    t0 = time.time() - elapsed_before
    bar = tqdm(range(start_iter, cfg.iterations), initial=start_iter, total=cfg.iterations, disable=rank != 0,
               dynamic_ncols=True, mininterval=5.0, file=sys.stderr)
    loss_avg, it = None, start_iter
    for it in bar:
        for g in optimizer.param_groups:
            g["lr"] = learning_rate(cfg, it)
        n_pred = cfg.predicted_long if cfg.predicted_long and it % cfg.long_every == cfg.long_every - 1 else cfg.predicted
        batch = torch.from_numpy(sampler.sample(cfg.batch_size)).to(device)
        n_obs = observed_length(cfg, rng)
        pred = model(batch[:, cfg.observed - n_obs:cfg.observed], n_pred)
        loss = loss_fn(pred, batch[:, cfg.observed:cfg.observed + n_pred])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.clip_grad:
            torch.nn.utils.clip_grad_norm_(net.parameters(), cfg.clip_grad)
        optimizer.step()
        lv = loss.item()
        loss_avg = lv if loss_avg is None else 0.98 * loss_avg + 0.02 * lv
        bar.set_postfix(loss=f"{loss_avg:.4f}", lr=f"{learning_rate(cfg, it):.1e}", refresh=False)
        done = it + 1
        seconds = time.time() - t0
        out_of_time = cfg.max_minutes is not None and seconds - elapsed_before >= 60 * cfg.max_minutes
        if world > 1 and cfg.max_minutes is not None:  # every rank must stop at the same iteration
            flag = torch.tensor([float(out_of_time)], device=device)
            torch.distributed.all_reduce(flag, op=torch.distributed.ReduceOp.MAX)
            out_of_time = bool(flag.item())
        if rank == 0 and (done % cfg.val_every == 0 or done == cfg.iterations or out_of_time):
            validate_and_export(done, seconds, loss_avg)
        if done % cfg.checkpoint_every == 0 or done == cfg.iterations or out_of_time:
            save_checkpoint(done, seconds)
        if out_of_time:
            print(f"stopping after {cfg.max_minutes} minutes at iteration {done}", file=sys.stderr)
            break
    bar.close()
    if world > 1:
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
    mirrored = ", and each mirrored left to right" if cfg.mirror else ""
    if cfg.dataset == "bvh":
        desc = f"BVH files of {os.path.abspath(cfg.bvh_dir)} except the validation file"
    else:
        desc = (f"Human3.6M subjects {cfg.train_subjects}" if cfg.dataset == "h36m" else
                "CMU mocap training files except the highest-numbered file of each action")
        desc += ", even and odd 25 fps phases" if cfg.odd_frames else ", even 25 fps phase"
    return {"description": desc + mirrored,
            "sequences": len(sequences), "frames": int(sum(len(s.frames) for s in sequences))}


if __name__ == "__main__":
    from .cli import main_entry
    main_entry(main)
