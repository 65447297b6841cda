"""Model files a user can pick, broken in their zip container or metadata text: each is refused
in one line of at most 200 characters naming the file, within 2 s, with no warning printed."""
import io
import json
import os
import time
import warnings
import zipfile

import numpy as np
import pytest

from pvred_blender.core import clips, skeletons
from pvred_blender.core.errors import PVREDError
from pvred_blender.core.modelfile import load_model
from tests.helpers import random_model_file
from tests.paths import SAMPLE_CLIP


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    path = tmp_path_factory.mktemp("good") / "good.npz"
    sample = clips.read_clip(SAMPLE_CLIP, skeletons.CMU.n_columns)
    random_model_file(path, skeletons.CMU, hidden=16, mask=sample[:, 3:].std(0) >= 1e-4)
    return path


def _members(path):
    with zipfile.ZipFile(path) as z:
        return {name: z.read(name) for name in z.namelist()}


def _write(path, members, method=zipfile.ZIP_STORED):
    with zipfile.ZipFile(path, "w", method) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return path


def _patch_headers(path, offset_local, offset_central, value):
    """Set a 2-byte field of every local and central directory header (method, flags)."""
    data = bytearray(open(path, "rb").read())
    for signature, offset in ((b"PK\x03\x04", offset_local), (b"PK\x01\x02", offset_central)):
        at = data.find(signature)
        while at >= 0:
            data[at + offset:at + offset + 2] = value.to_bytes(2, "little")
            at = data.find(signature, at + 4)
    open(path, "wb").write(bytes(data))
    return path


def _npy(array):
    buf = io.BytesIO()
    np.save(buf, array, allow_pickle=False)
    return buf.getvalue()


def _with_meta(good, tmp, text):
    members = _members(good)
    members["meta.npy"] = _npy(np.array(text))
    return _write(tmp, members)


def _cases(good, tmp):
    members = _members(good)
    meta = json.loads(str(np.load(good)["meta"]))
    weight = next(n for n in members if n != "meta.npy")
    yield "compression method 9", _patch_headers(_write(tmp / "m9.npz", members), 8, 10, 9), "compression method 9"
    yield "encryption flag", _patch_headers(_write(tmp / "enc.npz", members), 6, 8, 1), "encrypted"
    yield "5000-digit integer", _with_meta(good, tmp / "digits.npz", json.dumps(meta)[:-1] + ', "x": ' + "9" * 5000
                                           + "}"), "integer of 5000 digits"
    yield "deep metadata", _with_meta(good, tmp / "deep.npz", "[" * 100000 + "]" * 100000), "metadata"
    yield "meta without .npy", _write(tmp / "meta_name.npz", {("meta" if k == "meta.npy" else k): v
                                                              for k, v in members.items()}), "'meta'"
    yield "weight without .npy", _write(tmp / "w_name.npz", {(k[:-4] if k == weight else k): v
                                                             for k, v in members.items()}), weight[:-4][:30]
    yield "a member twice", _write(tmp / "twice.npz", {**members, "../" + weight: members[weight]}), "../"
    many = tmp / "many.npz"
    with zipfile.ZipFile(many, "w") as z:
        for k in range(30000):
            z.writestr(f"w{k}.npy", b"")
    yield "30000 empty members", many, "declares 30000 members"
    header = b"\x93NUMPY\x01\x00" + (b"{'descr': '<f4', 'fortran_order': False, 'shape': (" + b"(" * 3000
                                    + b"), }").ljust(6000) + b"\n"
    yield "nested .npy header", _write(tmp / "nested.npz", {**members, weight: header}), "not a pvred_blender model"
    skel = dict(meta["skeleton"], offsets=[[1e300, 0, 0]] + meta["skeleton"]["offsets"][1:])
    yield "1e300 bone offset", _with_meta(good, tmp / "offset.npz", json.dumps(dict(meta, skeleton=skel))), \
        "skeleton offsets reach"
    yield "1.14 MB metadata", _with_meta(good, tmp / "bigmeta.npz", json.dumps(dict(meta, pad="x" * 295_000))), \
        "MB, more than a model file holds (1 MB)"
    folder = tmp / "folder.npz"
    folder.mkdir()
    yield "a folder", folder, "a folder, not a model file"
    fifo = tmp / "fifo.npz"
    os.mkfifo(fifo)
    yield "a FIFO", fifo, "not a regular file"
    yield "absent", tmp / "absent.npz", "no such model file"


def test_every_broken_container_is_refused_in_one_short_line_quickly(good, tmp_path):
    seen = set()
    for case, path, expected in _cases(good, tmp_path):
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a RuntimeWarning printed to the user fails the case
            with pytest.raises(PVREDError) as err:
                load_model(path)
        seconds = time.perf_counter() - start
        message = str(err.value)
        assert seconds < 2.0, (case, seconds)
        assert "\n" not in message and len(message) <= 200, (case, len(message), message)
        assert os.path.basename(path) in message, (case, message)
        assert expected in message, (case, message)
        seen.add(case)
    assert len(seen) == 14


def test_the_good_file_still_loads(good):
    assert load_model(good).meta["hidden_size"] == 16
