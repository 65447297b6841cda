"""PVRED model files: one `.npz` of weights plus a JSON metadata string, no pickle.

Keys: "meta" (a unicode scalar holding JSON) and one array per weight, named as in the PyTorch
module (model/network.py). The one writer is `save_model`; the one reader is `load_model`,
which validates everything and raises PVREDError with a single line naming the file.
"""
import json
import os
import zipfile
import zlib

import numpy as np

from .atomic import atomic_path
from .errors import PVREDError
from .skeletons import Skeleton

FORMAT = "pvred_blender.model"
FORMAT_VERSION = 1
# optional metadata "inference": {"mirror_average": bool, "seam_frames": number 0..MAX_SEAM_FRAMES,
# "seam_skip": [joint names the seam leaves alone]} (engine.Engine.predict_clip),
# "self_check_shrink": [[seconds, s], ...] (core/selfcheck.py, SHRINK), "self_check_linear_frames":
# whole number 1..MAX_LINEAR_FRAMES (the check's Linear candidate: the velocity over that many last frame
# intervals, fewer where fewer were observed)
INFERENCE_KEYS = ("mirror_average", "seam_frames", "seam_skip", "self_check_shrink", "self_check_linear_frames")
MAX_SEAM_FRAMES = 1000
MAX_LINEAR_FRAMES = 8  # a few frames: a velocity, not a trend
MAX_SHRINK_KNOTS = 32
REQUIRED_META = ("format", "format_version", "architecture", "switches", "hidden_size", "pose_dim",
                 "input_columns", "output_columns", "fps", "observed_length", "predicted_length",
                 "skeleton", "training", "validation")


# The licence a model's training data gives it (../shared/data/README.md): meta["licence"]
LICENCE_CMU = "free for research and commercial use (CMU Graphics Lab Motion Capture Database)"
LICENCE_RESEARCH = "research use only: trained on Human3.6M motion, whose licence allows research use only"
LICENCE_UNKNOWN = "the licence of the motion it was trained on (not a bundled data set)"
CMU_DATA = ("cmu", "train_extra")  # the CMU training split; train_extra's CMU clips on the CC_Base skeleton


def licence_for(data):
    """The licence that follows from a model's training data names (meta["data"])."""
    if any("h36m" in d.lower() or "human3.6m" in d.lower() for d in data):
        return LICENCE_RESEARCH
    return LICENCE_CMU if all(d in CMU_DATA for d in data) else LICENCE_UNKNOWN


def research_only(model_file):
    """True when the model file's training data allows research use only (Human3.6M motion)."""
    return model_file.meta.get("licence") == LICENCE_RESEARCH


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


# read limits, checked from the archive's directory before anything is decompressed: the largest
# member of a hidden-2048 model is 2 * 2048 * 2048 float32 = 32 MB
MAX_MEMBER_BYTES = 128 * 2 ** 20
MAX_TOTAL_BYTES = 256 * 2 ** 20
MAX_META_BYTES = 2 ** 20
MAX_HIDDEN = 4096
MAX_FPS = 1000.0
MAX_LENGTH = 10000  # frames


def is_whole(value, lo, hi):
    return isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi


def is_number(value, lo, hi):
    return isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value) and \
        lo <= value <= hi


def valid_linear_frames(value):
    """Whether a self_check_linear_frames value is a whole number from 1 to MAX_LINEAR_FRAMES."""
    return is_whole(value, 1, MAX_LINEAR_FRAMES)


def seam_skip_problem(names, skeleton):
    """What is wrong with a seam_skip value (a list of distinct joint names of the skeleton), in a
    few words, or None."""
    if not isinstance(names, (list, tuple)):
        return f"seam_skip must be a list of joint names, got {type(names).__name__}"
    for i, name in enumerate(names):
        if not isinstance(name, str) or name not in skeleton.joint_names:
            return f"seam_skip: {_quote(repr(name), 60)} is not a joint of the {skeleton.name} skeleton"
        if name in names[:i]:
            return f"seam_skip repeats {_quote(repr(name), 60)}"
    return None


def valid_shrink(table):
    """A self-check trust table: [[seconds, s], ...], seconds increasing above 0, s from 0 to 1."""
    if not isinstance(table, (list, tuple)) or not 1 <= len(table) <= MAX_SHRINK_KNOTS:
        return False
    if not all(isinstance(k, (list, tuple)) and len(k) == 2 and is_number(k[0], 1e-6, 1e6) and is_number(k[1], 0.0, 1.0)
               for k in table):
        return False
    return all(a[0] < b[0] for a, b in zip(table, table[1:]))


def _check_fields(meta, where):
    """Each metadata field's type and range, before any is used (one line per problem)."""
    checks = (
        ("hidden_size", lambda v: is_whole(v, 1, MAX_HIDDEN), f"a whole number from 1 to {MAX_HIDDEN}"),
        ("pose_dim", lambda v: is_whole(v, 1, 3 * MAX_LENGTH), "a whole number from 1"),
        ("fps", lambda v: is_number(v, 1.0, MAX_FPS), f"a number from 1 to {MAX_FPS:g}"),
        ("observed_length", lambda v: is_whole(v, 2, MAX_LENGTH), f"a whole number from 2 to {MAX_LENGTH}"),
        ("predicted_length", lambda v: is_whole(v, 1, MAX_LENGTH), f"a whole number from 1 to {MAX_LENGTH}"),
        ("switches", lambda v: isinstance(v, dict) and all(isinstance(v.get(k), bool)
                                                           for k in ("velocity", "position", "qt")),
         "an object with velocity, position and qt true or false"),
        ("input_columns", lambda v: isinstance(v, list) and all(is_whole(c, 0, 10 ** 6) for c in v),
         "a list of column numbers"),
        ("output_columns", lambda v: isinstance(v, list) and all(is_whole(c, 0, 10 ** 6) for c in v),
         "a list of column numbers"),
        ("skeleton", lambda v: isinstance(v, dict), "an object"),
        ("training", lambda v: isinstance(v, dict), "an object"),
        ("validation", lambda v: isinstance(v, dict), "an object"),
    )
    for key, ok, what in checks:
        if not ok(meta[key]):
            shown = repr(meta[key])
            raise PVREDError(f"{where}: metadata {key} must be {what}, got {shown[:60]}")
    if "name" in meta and not isinstance(meta["name"], str):
        raise PVREDError(f"{where}: metadata name must be text, got {meta['name']!r:.60}")
    if "dropout" in meta and not is_number(meta["dropout"], 0.0, 1.0):  # recorded, unused at inference
        raise PVREDError(f"{where}: metadata dropout must be a number from 0 to 1, got {meta['dropout']!r:.60}")
    # what the model was trained on and the licence that follows from it (README's table of models)
    if "data" in meta and not (isinstance(meta["data"], list) and 0 < len(meta["data"]) <= 32
                               and all(isinstance(d, str) and 0 < len(d) <= 200 for d in meta["data"])):
        raise PVREDError(f"{where}: metadata data must be a list of data set names, got {meta['data']!r:.60}")
    if "licence" in meta and not (isinstance(meta["licence"], str) and 0 < len(meta["licence"]) <= 300):
        raise PVREDError(f"{where}: metadata licence must be text, got {meta['licence']!r:.60}")


def _validate(meta, weights, where):
    if not isinstance(meta, dict):
        raise PVREDError(f"{where}: metadata is not a JSON object")
    if meta.get("format") != FORMAT:
        raise PVREDError(f"{where}: not a pvred_blender model file (format {meta.get('format')!r})")
    if meta.get("format_version") != FORMAT_VERSION or isinstance(meta.get("format_version"), bool):
        raise PVREDError(f"{where}: unknown model format version {meta.get('format_version')!r} "
                         f"(this version reads {FORMAT_VERSION})")
    missing = [k for k in REQUIRED_META if k not in meta]
    if missing:
        raise PVREDError(f"{where}: metadata is missing {', '.join(missing)}")
    if meta["architecture"] != "pvred":
        raise PVREDError(f"{where}: unknown architecture {meta['architecture']!r:.60}")
    _check_fields(meta, where)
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
    if not isinstance(inference, dict) or any(k not in INFERENCE_KEYS for k in inference) or \
            not isinstance(inference.get("mirror_average", False), bool) or \
            not is_number(inference.get("seam_frames", 0), 0.0, MAX_SEAM_FRAMES) or \
            not valid_shrink(inference.get("self_check_shrink", [[1.0, 0.0]])) or \
            not valid_linear_frames(inference.get("self_check_linear_frames", 1)):
        raise PVREDError(f"{where}: bad inference settings {inference!r} (known: mirror_average true or false, "
                         f"seam_frames a number from 0 to {MAX_SEAM_FRAMES}, seam_skip joint names, "
                         f"self_check_shrink 1 to "
                         f"{MAX_SHRINK_KNOTS} [seconds, weight] pairs, seconds increasing above 0, weights 0 to 1, "
                         f"self_check_linear_frames a whole number from 1 to {MAX_LINEAR_FRAMES})")
    skip_problem = seam_skip_problem(inference.get("seam_skip", []), skel)
    if skip_problem:
        raise PVREDError(f"{where}: {skip_problem}")
    for which in ("input_columns", "output_columns"):
        cols = np.asarray(meta[which], dtype=np.int64)
        if len(cols) and cols.max() >= skel.n_columns:
            raise PVREDError(f"{where}: {which.replace('_', ' ')} outside the skeleton's {skel.n_columns} data columns")
        if len(set(cols.tolist())) != len(cols):
            raise PVREDError(f"{where}: {which.replace('_', ' ')} repeat a column")
    check_weights(weights, expected_shapes(meta), where, "a PVRED model")


def check_weights(weights, shapes, where, kind):
    """Every weight named in shapes ({name: shape}) there, of that shape, float16 or float32, finite,
    and no other member: PVREDError with one line naming the file (`where`) otherwise. kind: what
    the file is, for the refusal ("a PVRED model")."""
    unknown = sorted(set(weights) - set(shapes))
    if unknown:
        raise PVREDError(f"{where}: unexpected member {unknown[0]!r:.60} (not a weight of {kind})")
    for name, shape in shapes.items():
        if name not in weights:
            raise PVREDError(f"{where}: missing weight {name}")
        w = weights[name]
        if tuple(w.shape) != shape:
            raise PVREDError(f"{where}: weight {name} has shape {tuple(w.shape)}, expected {shape}")
        if w.dtype not in (np.float16, np.float32):
            raise PVREDError(f"{where}: weight {name} has dtype {w.dtype}, expected float16 or float32")
        if not np.all(np.isfinite(w)):
            raise PVREDError(f"{where}: weight {name} contains NaN or infinite values")


def write_archive(path, meta, arrays):
    """meta (JSON) and the arrays as one .npz, atomically (a temporary file renamed into place:
    never a partial file). Callers validate first."""
    text = json.dumps(meta, sort_keys=True)
    # the temporary name ends in .npz, or np.savez_compressed would append it
    with atomic_path(path, suffix=".tmp.npz") as temporary:
        np.savez_compressed(temporary, meta=np.array(text), **arrays)
    return path


def save_model(path, weights, meta, dtype="float32"):
    """Validate and write atomically."""
    path = os.fspath(path)
    meta = dict(meta, format=FORMAT, format_version=FORMAT_VERSION)
    arrays = {k: np.asarray(v, dtype=dtype) for k, v in weights.items()}
    _validate(meta, arrays, path)
    return write_archive(path, meta, arrays)


MAX_MEMBERS = 256       # a model file holds its metadata and a few dozen weight arrays
ZIP_METHODS = (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED)  # what np.savez and np.savez_compressed write
MAX_MESSAGE = 120       # the part of a refusal quoted from an error or a member name


def _quote(text, limit=MAX_MESSAGE):
    """text on one line, cut to `limit` characters (a refusal stays one short line)."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _shown_path(path):
    """The file as a refusal names it: its path, or its folder's last part and its name if long."""
    return path if len(path) <= 70 else os.path.join("...", os.path.basename(os.path.dirname(path)),
                                                     os.path.basename(path))[-70:]


def _megabytes(n):
    """n bytes in MB, to two decimals without trailing zeros (1.14, 300)."""
    return f"{n / 2 ** 20:.2f}".rstrip("0").rstrip(".")


def _count_members(path):
    """The member count the archive's end record declares, read before the directory is parsed
    (a directory of thousands of members takes seconds to parse); None where there is no record."""
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        size = f.tell()
        f.seek(max(0, size - (22 + 65535)))
        tail = f.read()
    at = tail.rfind(b"PK\x05\x06")
    if at < 0 or at + 22 > len(tail):
        return None
    return int.from_bytes(tail[at + 10:at + 12], "little")


def _check_archive(path):
    """The archive's directory, before anything is decompressed: at most MAX_MEMBERS members, each
    a plain .npy array stored or deflated, unencrypted, whose sizes stay under the caps (a header
    may claim any size; nothing is inflated to find out)."""
    if not zipfile.is_zipfile(path):
        raise PVREDError(f"{path}: not an .npz model file (not a zip archive; a renamed .npy, or truncated?)")
    declared = _count_members(path)
    if declared is not None and declared > MAX_MEMBERS:
        raise PVREDError(f"{path}: its archive declares {declared} members, more than a model file holds "
                         f"({MAX_MEMBERS})")
    try:
        with zipfile.ZipFile(path) as z:
            members = z.infolist()
    except (zipfile.BadZipFile, OSError, ValueError, NotImplementedError) as err:
        raise PVREDError(f"{path}: not a readable .npz model file ({_quote(err)})") from None
    if len(members) > MAX_MEMBERS:
        raise PVREDError(f"{path}: its archive holds {len(members)} members, more than a model file holds "
                         f"({MAX_MEMBERS})")
    seen, total = set(), 0
    for m in members:
        name = _quote(m.filename, 40)
        stem = m.filename[:-4] if m.filename.endswith(".npy") else ""
        if not all(part.isidentifier() for part in stem.split(".")) or m.filename in seen:
            raise PVREDError(f"{path}: member {name!r} is not one array named like a weight (NAME.npy, once)")
        if m.compress_type not in ZIP_METHODS:
            raise PVREDError(f"{path}: member {name!r} uses zip compression method {m.compress_type}; a model "
                             f"file's members are stored or deflated")
        if m.flag_bits & 0x1:
            raise PVREDError(f"{path}: member {name!r} is encrypted; a model file's members are not")
        seen.add(m.filename)
        cap = MAX_META_BYTES if m.filename == "meta.npy" else MAX_MEMBER_BYTES
        if m.file_size > cap:
            raise PVREDError(f"{path}: member {name!r} claims {_megabytes(m.file_size)} MB, "
                             f"more than a model file holds ({_megabytes(cap)} MB)")
        total += m.file_size
    if total > MAX_TOTAL_BYTES:
        raise PVREDError(f"{path}: members claim {total / 2 ** 20:.0f} MB in all, "
                         f"more than a model file holds ({MAX_TOTAL_BYTES // 2 ** 20} MB)")


def _limited_int(text):
    """JSON integers of at most 30 digits: a longer one is no setting of a model file (and Python
    refuses to convert integers of over 4300 digits)."""
    if len(text.lstrip("-")) > 30:
        raise ValueError(f"an integer of {len(text.lstrip('-'))} digits")
    return int(text)


def load_model(path):
    """The ModelFile at path, validated; PVREDError with one line naming the file otherwise."""
    return load_checked(path, _model_of)


def load_checked(path, make):
    """make(meta, arrays, path) of the archive at path (read_archive), or PVREDError with one line
    naming the file: the one reader of model files and in-between model files."""
    path = os.fspath(path)
    try:
        return make(*read_archive(path), path)
    except PVREDError as err:  # each message names the file: at most its short form, in one line
        text = str(err)
        if text.startswith(path):
            text = _shown_path(path) + text[len(path):]
        raise PVREDError(_quote(text, 200)) from None


def _model_of(meta, arrays, path):
    _validate(meta, arrays, path)
    weights = {k: v.astype(np.float32) for k, v in arrays.items()}
    return ModelFile(meta, weights, path)


def read_archive(path):
    """(metadata dict, arrays) of an .npz model archive, its directory checked before anything is
    decompressed and nothing unpickled; the metadata is not validated here."""
    if not os.path.exists(path):
        raise PVREDError(f"{path}: no such model file")
    if not os.path.isfile(path):
        what = "a folder" if os.path.isdir(path) else "not a regular file (a pipe, device or socket)"
        raise PVREDError(f"{path}: {what}, not a model file")
    _check_archive(path)
    try:
        with np.errstate(all="ignore"), np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, EOFError, zlib.error) as err:
        raise PVREDError(f"{path}: not a readable .npz model file ({_quote(err, 80)}); is it truncated or damaged?") \
            from None
    except ValueError as err:
        why = "not an .npz archive of plain arrays" if "pickle" in str(err) else _quote(str(err).splitlines()[0], 80)
        raise PVREDError(f"{path}: not a pvred_blender model file ({why})") from None
    except (OSError, zipfile.LargeZipFile, MemoryError, NotImplementedError, RuntimeError) as err:
        raise PVREDError(f"{path}: cannot be read as a model file ({_quote(err, 80)})") from None
    if "meta" not in arrays:
        raise PVREDError(f"{path}: not a pvred_blender model file (no metadata)")
    meta_array = arrays.pop("meta")
    if meta_array.shape != () or meta_array.dtype.kind != "U":
        raise PVREDError(f"{path}: not a pvred_blender model file (its metadata is not one text)")
    try:
        meta = json.loads(str(meta_array), parse_int=_limited_int)
    except RecursionError:
        raise PVREDError(f"{path}: metadata is not valid JSON (nested too deeply)") from None
    except (json.JSONDecodeError, TypeError, ValueError) as err:
        raise PVREDError(f"{path}: metadata is not valid JSON ({_quote(err, 80)})") from None
    if not isinstance(meta, dict):
        raise PVREDError(f"{path}: its metadata is not a JSON object")
    return meta, arrays
