"""Train an in-between model (Fill Gap): python -m model.train_gap --dataset cmu --out gap_cmu.npz

The network of pvred_blender/core/inbetween.py: from the motion on both sides of a gap it gives
the residual of the real motion over the gap's Hermite fill, on basis functions that keep both
seams. Windows are drawn uniformly from the training sequences (mirrored where the skeleton allows), one gap length
per batch, log-uniform from 2 frames to --max-seconds; the loss is each joint's turn (L1) weighted
by the length of the body below it (a turn moves that much), plus the root's shift in metres.
Validation: the Hermite fill and the network's on fixed windows of the validation data (CMU
validation files, S11), gaps of 5, 15, 30 and 45 frames at 30 fps, mean joint position error (m).
"""
import argparse
import json
import math
import os
import time

import numpy as np
import torch

from pvred_blender.core import inbetween, modelfile, planning, rotations, skeletons
from pvred_blender.core.errors import PVREDError

from . import augment, data

GAPS_30FPS = inbetween.GAPS_30FPS
# the in-between model's frame rate: CMU's 60 fps halved (context and gaps in fewer frames)
GAP_FPS = {"cmu": 30.0, "h36m": 25.0}


class GapNet(torch.nn.Module):
    """inbetween.GapModel in torch: the same layers, standardisation and scale."""

    def __init__(self, sizes, in_mean, in_scale, out_scale):
        super().__init__()
        self.layers = torch.nn.ModuleList(torch.nn.Linear(a, b) for a, b in zip(sizes, sizes[1:]))
        self.register_buffer("input_mean", torch.as_tensor(in_mean, dtype=torch.float32))
        self.register_buffer("input_scale", torch.as_tensor(in_scale, dtype=torch.float32))
        self.register_buffer("output_scale", torch.as_tensor(out_scale, dtype=torch.float32))

    def forward(self, x):
        h = (x - self.input_mean) / self.input_scale
        for i, layer in enumerate(self.layers):
            h = layer(h)
            if i < len(self.layers) - 1:
                h = torch.relu(h)
        return h * self.output_scale


class Clip:
    """One sequence at the gap model's rate: joint quaternions (T, J, 4), root positions (T, 3)."""

    def __init__(self, skeleton, frames, fps):
        w = planning.window_from_clip(skeleton, frames, fps)
        self.q = rotations.quat_continuity(rotations.expmap_to_quat(w.joint_expmaps), axis=0)
        self.p = w.root_positions
        self.fps = float(fps)


def load_clips(dataset, data_dir, split, extra=None, mirror=True):
    """Clips of the training ("train") or validation ("validation") sequences at GAP_FPS."""
    skel = skeletons.SKELETONS[dataset]
    if dataset == "h36m":
        subjects = data.H36M_TRAIN_SUBJECTS if split == "train" else (data.H36M_VALIDATION_SUBJECT,)
        seqs, phases = data.load_h36m(data_dir, subjects), (0,)
    else:
        seqs, phases = data.load_cmu(data_dir, split), (0, 1) if split == "train" else (0,)
        if extra:
            seqs = seqs + data.load_converted(extra, skel)
    if mirror and split == "train":
        try:
            seqs = augment.with_mirrored(seqs, skel)
        except PVREDError:  # the CMU skeleton's sides differ (its toes): it cannot be mirrored
            pass
    step = int(round(data.FPS[dataset] / GAP_FPS[dataset]))
    return [Clip(skel, s.frames[phase::step], GAP_FPS[dataset]) for s in seqs for phase in phases
            if len(s.frames) // step > 8]


def window(skel, clip, first, span, context):
    """(features, residual targets (span - 1, 3 J + 3)) of the gap from `first` to first + span."""
    last = first + span
    ends = inbetween.ends_from_frames(skel, clip.q, clip.p, first, last, context, clip.fps)
    s = np.arange(1, span) / span
    return inbetween.features(ends, skel), inbetween.residuals(ends, skel, clip.q[first + 1:last],
                                                               clip.p[first + 1:last], s)


def batch(skel, clips, rng, size, span, context):
    lengths = np.array([len(c.q) - span - 2 * context + 2 for c in clips], dtype=float)
    ok = lengths > 0
    chosen = rng.choice(np.flatnonzero(ok), size=size, p=lengths[ok] / lengths[ok].sum())
    pairs = [window(skel, clips[i], int(rng.integers(context - 1, context - 1 + lengths[i])), span, context)
             for i in chosen]
    return np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])


def joint_weights(skel):
    """(3 J + 3,) loss weights: each joint's turn by the length of the body below it (m, at least
    a centimetre), the root's shift by 1."""
    below = np.zeros(skel.n_joints)
    lengths = np.linalg.norm(skel.offsets, axis=-1) * skel.units_to_meters
    for j in range(skel.n_joints - 1, 0, -1):  # parents come before their children
        below[skel.parents[j]] += below[j] + lengths[j]
    return np.concatenate([np.repeat(np.maximum(below, 0.01), 3), np.ones(3)])


def random_span(rng, fps, max_seconds):
    return int(round(math.exp(rng.uniform(math.log(2), math.log(max_seconds * fps)))))


def validation_windows(skel, clips, fps, context, per_clip=4, seed=0):
    """{gap frames at 30 fps: [(clip index, first, span)]}, fixed."""
    rng = np.random.RandomState(seed)
    out = {}
    for gap30 in GAPS_30FPS:
        span = int(round((gap30 + 1) / 30.0 * fps))  # gap30 frames strictly between the two keys
        out[gap30] = [(i, int(f), span) for i, c in enumerate(clips) if len(c.q) - span - 2 * context > 0
                      for f in rng.randint(context - 1, len(c.q) - span - context, size=per_clip)]
    return out


def validate(skel, clips, windows, context, model=None):
    """{gap: (Hermite's error, the fill's)}: mean joint position error over the gap (m; world
    positions, root travel included)."""
    out = {}
    for gap, rows in windows.items():
        errs = []
        for i, first, span in rows:
            c = clips[i]
            ends = inbetween.ends_from_frames(skel, c.q, c.p, first, first + span, context, c.fps)
            s = np.arange(1, span) / span
            truth = world_positions(skel, c.q[first + 1:first + span], c.p[first + 1:first + span])
            row = []
            for m in (None, model):
                q, p = inbetween.fill(ends, skel, s, m)
                row.append(np.linalg.norm(world_positions(skel, q, p) - truth, axis=-1).mean() * skel.units_to_meters)
            errs.append(row)
        out[gap] = tuple(np.mean(errs, axis=0).tolist())
    return out


def world_positions(skel, q, p):
    return skeletons.forward_kinematics(skel, rotations.quat_to_expmap(q), p)


def export(path, net, cfg, skel, fps, history):
    weights = {"input_mean": net.input_mean.numpy(), "input_scale": net.input_scale.numpy(),
               "output_scale": net.output_scale.numpy()}
    for i, layer in enumerate(net.layers):
        weights[f"layer{i}.weight"] = layer.weight.detach().numpy()
        weights[f"layer{i}.bias"] = layer.bias.detach().numpy()
    names = ["cmu"] + (["train_extra"] if cfg.extra else []) if cfg.dataset == "cmu" else \
        ["h36m S" + ",".join(str(s) for s in data.H36M_TRAIN_SUBJECTS)]
    meta = {"name": os.path.splitext(os.path.basename(path))[0], "skeleton": skel.to_dict(), "fps": fps,
            "context": cfg.context, "n_basis": cfg.n_basis, "hidden": list(cfg.hidden),
            "n_features": inbetween.n_features(skel, cfg.context), "n_layers": len(cfg.hidden) + 1,
            "data": names, "licence": modelfile.licence_for(names),
            "training": {k: v for k, v in vars(cfg).items() if k != "out"}, "validation": history}
    inbetween.save_gap_model(path, weights, meta, dtype=cfg.dtype)


def train(cfg):
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    skel, fps = skeletons.SKELETONS[cfg.dataset], GAP_FPS[cfg.dataset]
    clips = load_clips(cfg.dataset, cfg.data_dir, "train", cfg.extra)
    val_clips = load_clips(cfg.dataset, cfg.data_dir, "validation")
    val_windows = validation_windows(skel, val_clips, fps, cfg.context, cfg.val_per_clip)
    x, r = zip(*(batch(skel, clips, rng, 64, random_span(rng, fps, cfg.max_seconds), cfg.context)
                 for _ in range(16)))
    x = np.concatenate(x)
    r_std = np.sqrt(np.mean(np.concatenate([v.reshape(-1, v.shape[-1]) for v in r]) ** 2, axis=0)) + 1e-4
    sizes = [x.shape[1]] + list(cfg.hidden) + [cfg.n_basis * r_std.size]
    net = GapNet(sizes, x.mean(0), np.maximum(x.std(0), 1e-3), np.tile(r_std, cfg.n_basis))
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    w = torch.as_tensor(joint_weights(skel), dtype=torch.float32)
    history, start = [], time.time()
    for it in range(1, cfg.iterations + 1):
        for g in opt.param_groups:
            g["lr"] = cfg.lr_final + 0.5 * (cfg.lr - cfg.lr_final) * (1 + math.cos(math.pi * it / cfg.iterations))
        span = random_span(rng, fps, cfg.max_seconds)
        xb, rb = batch(skel, clips, rng, cfg.batch_size, span, cfg.context)
        phi = torch.as_tensor(inbetween.basis(np.arange(1, span) / span, cfg.n_basis), dtype=torch.float32)
        coef = net(torch.as_tensor(xb, dtype=torch.float32)).reshape(len(xb), cfg.n_basis, -1)
        loss = (torch.abs(torch.einsum("nk,bkd->bnd", phi, coef) - torch.as_tensor(rb, dtype=torch.float32))
                * w).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        done = it == cfg.iterations or time.time() - start > cfg.max_minutes * 60
        if it % cfg.val_every == 0 or done:
            export(cfg.out, net, cfg, skel, fps, history)
            scores = validate(skel, val_clips, val_windows, cfg.context, inbetween.load_gap_model(cfg.out))
            history.append({"iteration": it, "loss": float(loss), "minutes": (time.time() - start) / 60,
                            "gaps": {str(k): v for k, v in scores.items()}})
            export(cfg.out, net, cfg, skel, fps, history)
            print(json.dumps(history[-1]), flush=True)
        if done:
            break
    return net


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", choices=("cmu", "h36m"), required=True)
    ap.add_argument("--data-dir", default="../shared/data")
    ap.add_argument("--extra", help="a converted data set file (CMU skeleton) trained on too")
    ap.add_argument("--out", required=True)
    ap.add_argument("--context", type=int, default=10)
    ap.add_argument("--n-basis", type=int, default=6)
    ap.add_argument("--hidden", type=int, nargs="+", default=[512, 512])
    ap.add_argument("--max-seconds", type=float, default=4.0)
    ap.add_argument("--batch-size", type=int, default=128)
    ap.add_argument("--iterations", type=int, default=3000)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--lr-final", type=float, default=1e-5)
    ap.add_argument("--val-every", type=int, default=500)
    ap.add_argument("--val-per-clip", type=int, default=4)
    ap.add_argument("--max-minutes", type=float, default=1e9)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dtype", default="float16", choices=("float16", "float32"))
    cfg = ap.parse_args(argv)
    if cfg.context < 2 or cfg.n_basis < 1:
        raise PVREDError("--context must be at least 2 and --n-basis at least 1")
    return cfg


def main():
    train(parse())


if __name__ == "__main__":
    from .cli import main_entry
    main_entry(main)
