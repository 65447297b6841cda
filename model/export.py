"""PyTorch PVRED <-> model file (.npz). The writer itself is pvred_blender.core.modelfile.save_model."""
import os

import numpy as np
import torch

from pvred_blender.core import modelfile
from pvred_blender.core.engine import fill_predicted_columns
from pvred_blender.core.errors import PVREDError
from pvred_blender.core.modelfile import CMU_DATA, licence_for

from .network import PVRED


def data_names(dataset, extra_data=None, bvh_dir=None, init_data=()):
    """meta["data"] of a trained model: its initialisation's data, the data set it was trained on,
    and each --extra-data file (its name without the folder and .npz)."""
    own = f"bvh:{os.path.basename(os.path.normpath(bvh_dir))}" if dataset == "bvh" and bvh_dir else dataset
    extra = [os.path.splitext(os.path.basename(f))[0] for f in (extra_data or "").split(",") if f]
    return list(dict.fromkeys([*init_data, own, *extra]))


def export(module, path, skeleton, qt, observed, predicted, training, validation, float16=False, name=None, fps=25,
           observed_min=None, data=None):
    module = getattr(module, "module", module)  # unwrap DistributedDataParallel
    weights = {k: v.cpu().numpy() for k, v in module.paper_state_dict().items()}
    cols = skeleton.pose_columns.tolist()
    meta = {
        "name": name or skeleton.name,
        "architecture": "pvred",
        "switches": {"velocity": module.use_velocity, "position": module.use_position, "qt": bool(qt)},
        "hidden_size": module.hidden_size,
        "pose_dim": module.pose_dim,
        "dropout": module.dropout.p,
        "input_columns": cols,
        "output_columns": cols,
        "fps": float(fps),
        "observed_length": observed,
        "predicted_length": predicted,
        "skeleton": skeleton.to_dict(),
        "training": training,
        "validation": validation,
    }
    if observed_min is not None:  # trained on observed lengths from observed_min to observed
        meta["observed_min"] = int(observed_min)
    if data:
        meta["data"], meta["licence"] = list(data), licence_for(data)
    return modelfile.save_model(path, weights, meta, dtype="float16" if float16 else "float32")


def module_from_model(model_file, dropout=None):
    """A PVRED module holding a model file's weights (for --init and the engine tests)."""
    m = model_file.meta
    net = PVRED(m["pose_dim"], m["hidden_size"], m["switches"]["velocity"], m["switches"]["position"],
                m.get("dropout", 0.2) if dropout is None else dropout, m["observed_length"])
    state = {k: torch.from_numpy(np.asarray(v, dtype=np.float32)) for k, v in model_file.weights.items()}
    missing, unexpected = net.load_state_dict(state, strict=False)
    if missing or unexpected:
        raise PVREDError(f"{model_file.path}: weights do not match the network ({missing or unexpected})")
    return net


def torch_predictor(net, columns, device="cpu"):
    """predict(observed (W, M, columns), n) -> (W, n, columns) with the torch module in eval mode."""
    columns = np.asarray(columns)

    def predict(observed, n_future):
        was_training = net.training
        net.eval()
        with torch.no_grad():
            x = torch.as_tensor(observed[:, :, columns], dtype=torch.float32, device=device)
            pred = net(x, n_future).cpu().numpy().astype(np.float64)
        net.train(was_training)
        return fill_predicted_columns(observed, pred, columns)
    return predict


def _shrink_table(text):
    """'0.04:1,0.08:0.5' -> [[0.04, 1.0], [0.08, 0.5]]; one line naming the problem otherwise."""
    try:
        table = [[float(x) for x in pair.split(":")] for pair in text.split(",")]
    except ValueError:
        table = None
    if table is None or not all(len(k) == 2 for k in table) or not modelfile.valid_shrink(table):
        raise PVREDError(f"--self-check-shrink {text!r}: expected 1 to {modelfile.MAX_SHRINK_KNOTS} 'seconds:s' "
                         f"pairs, comma-separated, with seconds increasing above 0 and every s from 0 to 1")
    return table


def _updated_meta(a, mf):
    """The model file's metadata with the settings model.export was given."""
    from pvred_blender.core import mirror
    meta = dict(mf.meta)
    if a.fps is not None:
        meta["fps"] = a.fps
    if a.name is not None:
        meta["name"] = a.name
    if a.data is not None:
        meta["data"] = [d.strip() for d in a.data.split(",") if d.strip()]
        meta["licence"] = licence_for(meta["data"])
    if a.seam_frames is not None:
        meta["inference"] = {**meta.get("inference", {}), "seam_frames": a.seam_frames}
    if a.seam_skip is not None:
        names = [n.strip() for n in a.seam_skip.split(",") if n.strip()]
        problem = modelfile.seam_skip_problem(names, mf.skeleton)
        if problem:
            raise PVREDError(f"--seam-skip: {problem}")
        meta["inference"] = {**meta.get("inference", {}), "seam_skip": names}
    if a.self_check_shrink is not None:
        meta["inference"] = {**meta.get("inference", {}), "self_check_shrink": _shrink_table(a.self_check_shrink)}
    if a.self_check_linear_frames is not None:
        if not modelfile.valid_linear_frames(a.self_check_linear_frames):
            raise PVREDError(f"--self-check-linear-frames must be a whole number from 1 to "
                             f"{modelfile.MAX_LINEAR_FRAMES}, got {a.self_check_linear_frames}")
        meta["inference"] = {**meta.get("inference", {}), "self_check_linear_frames": a.self_check_linear_frames}
    if a.mirror_average is not None:
        meta["inference"] = {**meta.get("inference", {}), "mirror_average": a.mirror_average}
        if a.mirror_average:
            mirror.mirror_permutation(mf.skeleton)  # one line, and no file, for a skeleton that does not mirror
    return meta


def main(argv=None):
    """python -m model.export IN.npz OUT.npz [--float16] [--clip FILE] [--mirror-average]
    [--seam-frames N] [--seam-skip J,...] [--self-check-shrink T] [--self-check-linear-frames K] [--fps F]:
    re-save a model file (in float16: and with --clip report how far the numpy engine's output moves
    on real windows, the bundled files must stay < 1e-3; --mirror-average: with that inference
    setting, checked against the skeleton; --seam-frames, --seam-skip, --self-check-shrink,
    --self-check-linear-frames: those inference settings; --fps: a corrected frame rate)."""
    import argparse

    from pvred_blender.core import clips
    from pvred_blender.core.engine import Engine
    p = argparse.ArgumentParser(prog="python -m model.export",
                                description="Rewrite a model file: float16 weights, inference settings, its name or "
                                            "frame rate (the weights otherwise unchanged).")
    p.add_argument("src", help="an exported model file (.npz). A training checkpoint (.ckpt) is not one: the "
                               "trainer writes the model file at every validation (--out, --keep-exports)")
    p.add_argument("dst", help="the model file to write (whole or not at all)")
    p.add_argument("--float16", action="store_true", help="store the weights as float16 (half the file)")
    p.add_argument("--clip", help="a data file of the model's skeleton to measure on")
    p.add_argument("--mirror-average", action=argparse.BooleanOptionalAction, default=None,
                   help="store whether the engine averages with the mirrored prediction of the mirrored clip")
    p.add_argument("--seam-frames", type=float,
                   help="store the seam blend's frames as an inference setting (core/seam.py; 0 = off)")
    p.add_argument("--seam-skip", help="comma-separated joint names the seam blend leaves as predicted "
                                        "(inference setting seam_skip), e.g. lhand,lfingers,lthumb")
    p.add_argument("--self-check-shrink",
                   help="store the self-check's trust table (core/selfcheck.py, SHRINK) as 'seconds:s,...', "
                        "e.g. 0.04:1,0.08:1,0.16:0.65 (experiments/fit_self_check.py prints it)")
    p.add_argument("--self-check-linear-frames", type=int,
                   help="store how many last frames the self-check's Linear candidate takes its velocity over "
                        "(inference setting self_check_linear_frames, 1 = the last two frames')")
    p.add_argument("--name", help="the model's name (the report line and summary['model'] say it), e.g. humanoid")
    p.add_argument("--data", help="comma-separated names of the data the model was trained on, fine-tunes included "
                                   f"(meta['data']), e.g. cmu,train_extra; the licence follows ({', '.join(CMU_DATA)}: "
                                   "commercial use allowed; any h36m: research only)")
    p.add_argument("--fps", type=float,
                   help="the model's frame rate, where its file recorded it wrong (CMU models trained before "
                        "the data set's 60 fps was known were marked 25)")
    a = p.parse_args(argv)
    mf = modelfile.load_model(a.src)
    meta = _updated_meta(a, mf)
    skel = mf.skeleton
    # the clip is read before anything is written: a bad --clip leaves no output file
    frames = clips.read_clip(a.clip, skel.n_columns)[::2] if a.clip else None
    modelfile.save_model(a.dst, mf.weights, meta, dtype="float16" if a.float16 else "float32")
    if a.clip:
        starts = np.linspace(0, len(frames) - 50, 8).astype(int)
        obs = np.stack([frames[s:s + 50] for s in starts])
        # both with the written file's inference setting, so only the float16 rounding differs
        e16 = Engine(a.dst)
        e32 = Engine(mf, mirror_average=e16.mirror_average, seam_frames=e16.seam_frames, seam_skip=e16.seam_skip)
        d = max(np.abs(e32.predict_clip(o, 25) - e16.predict_clip(o, 25)).max() for o in obs)
        print(f"max |float16 - float32| of 25 predicted frames on 8 windows of {os.path.basename(a.clip)}: {d:.2e}")
    print(f"wrote {a.dst} ({os.path.getsize(a.dst) / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    from .cli import main_entry
    main_entry(main)
