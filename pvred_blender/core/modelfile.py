"""PVRED model files: one `.npz` of weights plus a JSON metadata string, no pickle.

Keys: "meta" (a unicode scalar holding JSON) and one array per weight, named as in the PyTorch
module (model/network.py). The one writer is `save_model`; the one reader is `load_model`,
which validates everything and raises PVREDError with a single line naming the file.
"""
import json
import os
import zipfile

import numpy as np

from .atomic import atomic_path
from .errors import PVREDError
from .skeletons import Skeleton

FORMAT = "pvred_blender.model"
FORMAT_VERSION = 1
# optional metadata "inference": {"mirror_average": bool} (engine.Engine.predict_clip)
INFERENCE_KEYS = ("mirror_average",)
REQUIRED_META = ("format", "format_version", "architecture", "switches", "hidden_size", "pose_dim",
                 "input_columns", "output_columns", "fps", "observed_length", "predicted_length",
                 "skeleton", "training", "validation")


def expected_shapes(meta):
    """Weight name -> shape implied by the metadata."""
    H, D = int(meta["hidden_size"]), int(meta["pose_dim"])
    sw = meta["switches"]
    n_inputs = D * (1 + int(bool(sw["velocity"])) + int(bool(sw["position"])))
    return {
        "cell.input_weights.weight": (3 * H, n_inputs),
        "cell.input_weights.bias": (3 * H,),
        "cell.gate_weights.weight": (2 * H, H),
        "cell.candidate_weights.weight": (H, H),
        "velocity_out.weight": (D, H),
        "velocity_out.bias": (D,),
        "active_mask": (D,),
    }


class ModelFile:
    """A validated model: `meta` (dict), `weights` (name -> float32 array), `skeleton`."""

    def __init__(self, meta, weights, path=None):
        self.meta = meta
        self.weights = weights
        self.path = path
        self.skeleton = Skeleton.from_dict(meta["skeleton"])

    @property
    def name(self):
        return self.meta.get("name") or os.path.splitext(os.path.basename(self.path or "model"))[0]


def _validate(meta, weights, where):
    if not isinstance(meta, dict):
        raise PVREDError(f"{where}: metadata is not a JSON object")
    if meta.get("format") != FORMAT:
        raise PVREDError(f"{where}: not a pvred_blender model file (format {meta.get('format')!r})")
    if meta.get("format_version") != FORMAT_VERSION:
        raise PVREDError(f"{where}: unknown model format version {meta.get('format_version')!r} "
                         f"(this version reads {FORMAT_VERSION})")
    missing = [k for k in REQUIRED_META if k not in meta]
    if missing:
        raise PVREDError(f"{where}: metadata is missing {', '.join(missing)}")
    if meta["architecture"] != "pvred":
        raise PVREDError(f"{where}: unknown architecture {meta['architecture']!r}")
    for k in ("velocity", "position", "qt"):
        if k not in meta["switches"]:
            raise PVREDError(f"{where}: metadata switches lack {k!r}")
    D = meta["pose_dim"]
    if len(meta["input_columns"]) != D or len(meta["output_columns"]) != D:
        raise PVREDError(f"{where}: pose_dim {D} but {len(meta['input_columns'])} input and "
                         f"{len(meta['output_columns'])} output columns")
    try:
        skel = Skeleton.from_dict(meta["skeleton"])
    except (ValueError, KeyError, TypeError) as err:
        raise PVREDError(f"{where}: bad skeleton ({err})") from None
    n_obs, n_min = meta["observed_length"], meta.get("observed_min", meta["observed_length"])
    if not (isinstance(n_obs, int) and isinstance(n_min, int) and 2 <= n_min <= n_obs):
        raise PVREDError(f"{where}: observed lengths must be whole numbers with 2 <= observed_min <= observed_length, "
                         f"got {n_min!r} and {n_obs!r}")
    inference = meta.get("inference", {})
    if not isinstance(inference, dict) or any(k not in INFERENCE_KEYS or not isinstance(v, bool)
                                              for k, v in inference.items()):
        raise PVREDError(f"{where}: bad inference settings {inference!r} "
                         f"(known: {', '.join(INFERENCE_KEYS)}, true or false)")
    cols = np.asarray(meta["input_columns"])
    if cols.min() < 0 or cols.max() >= skel.n_columns:
        raise PVREDError(f"{where}: input columns outside the skeleton's {skel.n_columns} data columns")
    for name, shape in expected_shapes(meta).items():
        if name not in weights:
            raise PVREDError(f"{where}: missing weight {name}")
        w = weights[name]
        if tuple(w.shape) != shape:
            raise PVREDError(f"{where}: weight {name} has shape {tuple(w.shape)}, expected {shape}")
        if w.dtype not in (np.float16, np.float32):
            raise PVREDError(f"{where}: weight {name} has dtype {w.dtype}, expected float16 or float32")
        if not np.all(np.isfinite(w)):
            raise PVREDError(f"{where}: weight {name} contains NaN or infinite values")


def save_model(path, weights, meta, dtype="float32"):
    """Validate and write atomically (a temporary file renamed into place: never a partial file)."""
    path = os.fspath(path)
    meta = dict(meta, format=FORMAT, format_version=FORMAT_VERSION)
    arrays = {k: np.asarray(v, dtype=dtype) for k, v in weights.items()}
    _validate(meta, arrays, path)
    text = json.dumps(meta, sort_keys=True)
    # the temporary name ends in .npz, or np.savez_compressed would append it
    with atomic_path(path, suffix=".tmp.npz") as temporary:
        np.savez_compressed(temporary, meta=np.array(text), **arrays)
    return path


def load_model(path):
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise PVREDError(f"{path}: no such model file")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, EOFError) as err:
        raise PVREDError(f"{path}: not a readable .npz model file ({err}); is it truncated?") from None
    except ValueError as err:
        why = "not an .npz archive of plain arrays" if "pickle" in str(err) else str(err).splitlines()[0]
        raise PVREDError(f"{path}: not a pvred_blender model file ({why})") from None
    except (OSError, zipfile.LargeZipFile) as err:
        raise PVREDError(f"{path}: cannot be read as a model file ({err})") from None
    if "meta" not in arrays:
        raise PVREDError(f"{path}: not a pvred_blender model file (no metadata)")
    try:
        meta = json.loads(str(arrays.pop("meta")))
    except (json.JSONDecodeError, TypeError) as err:
        raise PVREDError(f"{path}: metadata is not valid JSON ({err})") from None
    _validate(meta, arrays, path)
    weights = {k: v.astype(np.float32) for k, v in arrays.items()}
    return ModelFile(meta, weights, path)
