"""Corrupted model files, fed to the loader and the engine (numpy only; run in a subprocess by
tests/test_modelfile_fuzz.py so that its peak memory is measured alone), from the repository:
python -m tests.fuzz_model_files GOOD.npz WORKDIR OUT.json

Writes {"cases": n, "outcomes": {case: "ok" | "refused: <line>" | "crash: <traceback line>"}}.
"""
import json
import os
import resource
import struct
import sys
import traceback
import zipfile

import numpy as np

from pvred_blender.core import clips, modelfile, skeletons
from pvred_blender.core.engine import Engine
from pvred_blender.core.errors import PVREDError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

BAD_VALUES = [None, "abc", -1, 0, 10 ** 9, [], {}, True, 1.5, float("nan"), float("inf"), [1, "x"]]
SKELETON_FIELDS = ["name", "joint_names", "parents", "offsets", "units_to_meters", "up_axis", "root_rotation"]


def _arrays(path):
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return json.loads(str(arrays.pop("meta"))), arrays


def _write(path, meta, arrays, meta_text=None):
    np.savez(path, meta=np.array(json.dumps(meta) if meta_text is None else meta_text), **arrays)


def cases(good, work):
    """(name, path) of every corrupted file, written into work."""
    raw = open(good, "rb").read()
    rng = np.random.default_rng(7)
    out = []

    def add(name, data=None, meta=None, arrays=None, meta_text=None):
        path = os.path.join(work, f"case{len(out):03d}.npz")
        if data is not None:
            open(path, "wb").write(data)
        else:
            _write(path, meta, arrays, meta_text)
        out.append((name, path))

    for frac in np.linspace(0.02, 0.98, 20):
        add(f"truncated at {frac:.2f}", raw[: int(len(raw) * frac)])
    for k in range(40):
        data = bytearray(raw)
        for pos in rng.integers(0, len(data), 1 + k % 4):
            data[pos] ^= 1 << int(rng.integers(0, 8))
        add(f"bit flips {k}", bytes(data))
    meta, arrays = _arrays(good)
    for key in list(meta):
        for value in BAD_VALUES:
            add(f"meta {key} = {value!r}", meta=dict(meta, **{key: value}), arrays=arrays)
    for key in SKELETON_FIELDS:
        for value in BAD_VALUES:
            add(f"skeleton {key} = {value!r}", meta=dict(meta, skeleton=dict(meta["skeleton"], **{key: value})),
                arrays=arrays)
    for name in arrays:
        add(f"{name} wrong shape", meta=meta, arrays=dict(arrays, **{name: np.zeros((3, 2), np.float32)}))
        add(f"{name} int dtype", meta=meta, arrays=dict(arrays, **{name: arrays[name].astype(np.int32)}))
        add(f"{name} huge values", meta=meta, arrays=dict(arrays, **{name: np.full_like(arrays[name], 3e38)}))
    add("metadata not JSON", meta=meta, arrays=arrays, meta_text="{not json")
    add("metadata a list", meta=meta, arrays=arrays, meta_text="[1, 2]")
    add("metadata deeply nested", meta=meta, arrays=arrays, meta_text="[" * 100000 + "]" * 100000)
    add("extra member", meta=meta, arrays=dict(arrays, junk=np.zeros(10, np.float32)))
    path = os.path.join(work, "no_meta.npz")
    np.savez(path, **arrays)
    out.append(("no metadata", path))
    path = os.path.join(work, "npy_renamed.npz")
    np.save(path[:-4] + ".npy", np.zeros(5))
    os.replace(path[:-4] + ".npy", path)
    out.append(("a .npy renamed .npz", path))
    # oversized members: 300 MB of zeros, compressed on the way (the file stays small)
    path = os.path.join(work, "oversized.npz")
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        with z.open("cell.gate_weights.weight.npy", "w", force_zip64=True) as f:
            chunk = bytes(2 ** 20)
            for _ in range(300):
                f.write(chunk)
    out.append(("a 300 MB member", path))
    # a header claiming 4 GB for a small member (the central directory's uncompressed size)
    data = bytearray(raw)
    at = data.find(b"PK\x01\x02")
    data[at + 24:at + 28] = struct.pack("<I", 0xFFFFFFF0)
    add("a member claiming 4 GB", bytes(data))
    return [(n, p) for n, p in out if n]


def run(good, work):
    clip = clips.read_clip(os.path.join(ROOT, "pvred_blender", "samples", "cmu_walking_5.txt.gz"),
                           skeletons.CMU.n_columns)[::2][:50]
    outcomes = {}
    for name, path in cases(good, work):
        try:
            mf = modelfile.load_model(path)
            engine = Engine(mf)
            with np.errstate(all="ignore"):
                prediction = engine.predict_clip(clip[:, :mf.skeleton.n_columns] if
                                                 mf.skeleton.n_columns <= clip.shape[1] else clip, 5)
            if not np.all(np.isfinite(prediction)):
                raise PVREDError("non-finite prediction")  # what plan_extension refuses
            outcomes[name] = "ok"
        except PVREDError as err:
            text = str(err)
            outcomes[name] = "refused: " + text if "\n" not in text else "crash: multi-line " + text[:200]
        except Exception:
            outcomes[name] = "crash: " + traceback.format_exc().strip().splitlines()[-1]
    return outcomes


if __name__ == "__main__":
    good, work, out = sys.argv[1:4]
    result = run(good, work)
    with open(out, "w") as f:
        json.dump({"cases": len(result), "outcomes": result,
                   "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}, f, indent=1)
