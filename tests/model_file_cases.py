"""Model files broken in their zip container or metadata text, for the numpy test
(tests/test_model_file_containers.py) and the Blender suites (ux_suite.py): each case is
(name, path, a part of the one-line refusal). No pytest or bpy here."""
import io
import json
import os
import zipfile

import numpy as np

CASES = 14


def members_of(path):
    with zipfile.ZipFile(path) as z:
        return {name: z.read(name) for name in z.namelist()}


def write_zip(path, members, method=zipfile.ZIP_STORED):
    with zipfile.ZipFile(path, "w", method) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return path


def patch_headers(path, offset_local, offset_central, value):
    """Set a 2-byte field of every local and central directory header (method, flags)."""
    data = bytearray(open(path, "rb").read())
    for signature, offset in ((b"PK\x03\x04", offset_local), (b"PK\x01\x02", offset_central)):
        at = data.find(signature)
        while at >= 0:
            data[at + offset:at + offset + 2] = value.to_bytes(2, "little")
            at = data.find(signature, at + 4)
    open(path, "wb").write(bytes(data))
    return path


def npy_bytes(array):
    buf = io.BytesIO()
    np.save(buf, array, allow_pickle=False)
    return buf.getvalue()


def with_meta(good, tmp, text):
    members = members_of(good)
    members["meta.npy"] = npy_bytes(np.array(text))
    return write_zip(tmp, members)


def cases(good, tmp):
    """Yield (case, path, expected part of the refusal) for each broken file, written under tmp."""
    members = members_of(good)
    meta = json.loads(str(np.load(good)["meta"]))
    weight = next(n for n in members if n != "meta.npy")
    yield "compression method 9", patch_headers(write_zip(tmp / "m9.npz", members), 8, 10, 9), "compression method 9"
    yield "encryption flag", patch_headers(write_zip(tmp / "enc.npz", members), 6, 8, 1), "encrypted"
    yield "5000-digit integer", with_meta(good, tmp / "digits.npz", json.dumps(meta)[:-1] + ', "x": ' + "9" * 5000
                                           + "}"), "integer of 5000 digits"
    yield "deep metadata", with_meta(good, tmp / "deep.npz", "[" * 100000 + "]" * 100000), "metadata"
    yield "meta without .npy", write_zip(tmp / "meta_name.npz", {("meta" if k == "meta.npy" else k): v
                                                              for k, v in members.items()}), "'meta'"
    yield "weight without .npy", write_zip(tmp / "w_name.npz", {(k[:-4] if k == weight else k): v
                                                             for k, v in members.items()}), weight[:-4][:30]
    yield "a member twice", write_zip(tmp / "twice.npz", {**members, "../" + weight: members[weight]}), "../"
    many = tmp / "many.npz"
    with zipfile.ZipFile(many, "w") as z:
        for k in range(30000):
            z.writestr(f"w{k}.npy", b"")
    yield "30000 empty members", many, "declares 30000 members"
    header = b"\x93NUMPY\x01\x00" + (b"{'descr': '<f4', 'fortran_order': False, 'shape': (" + b"(" * 3000
                                    + b"), }").ljust(6000) + b"\n"
    yield "nested .npy header", write_zip(tmp / "nested.npz", {**members, weight: header}), "not a pvred_blender model"
    skel = dict(meta["skeleton"], offsets=[[1e300, 0, 0]] + meta["skeleton"]["offsets"][1:])
    yield "1e300 bone offset", with_meta(good, tmp / "offset.npz", json.dumps(dict(meta, skeleton=skel))), \
        "skeleton offsets reach"
    yield "1.14 MB metadata", with_meta(good, tmp / "bigmeta.npz", json.dumps(dict(meta, pad="x" * 295_000))), \
        "MB, more than a model file holds (1 MB)"
    folder = tmp / "folder.npz"
    folder.mkdir()
    yield "a folder", folder, "a folder, not a model file"
    fifo = tmp / "fifo.npz"
    os.mkfifo(fifo)
    yield "a FIFO", fifo, "not a regular file"
    yield "absent", tmp / "absent.npz", "no such model file"
