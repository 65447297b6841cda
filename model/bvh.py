"""BVH files <-> the dataset convention (skeleton + exp-map clips), for training on your own data.

Parsing and Euler decomposition use pybvh (PyPI, MIT, numpy-only at run time, maintained in
2026): its reader handles any channel order per joint and end sites, and its rotation helpers
use the BVH convention (intrinsic, R = R1 R2 R3 in the channel order). The writer is ours (a few
lines of text), so the project can ship dataset clips as BVH for Blender's importer.

Convention: BVH rest frames are parallel to the file's axes, Y up like the datasets; a file whose
rest pose stands along Z (Blender's BVH exporter writes Blender's Z-up axes) is turned to Y up on
reading. Position channels on joints other than the root (Blender's exporter gives them to every
bone not connected to its parent) are taken as the joint's offset where they never change.
A joint's BVH rotation R (column vectors) is the dataset's local rotation Rodrigues(-e), so
e = -log(R); the root's rotation is the absolute orientation (root_rotation "absolute").
End sites are not joints (they carry no rotation).
"""
import os
import tempfile
import warnings

import numpy as np

from pvred_blender.core import rotations, skeletons
from pvred_blender.core.atomic import write_text
from pvred_blender.core.errors import PVREDError


def _pybvh():
    try:
        import pybvh
        import pybvh.rotations
    except ImportError:
        raise PVREDError("reading BVH files needs the pybvh package: bash scripts/setup.sh installs it") from None
    return pybvh


def read_bvh(path, name=None, units_to_meters=None):
    """(Skeleton, clip (T, 3 + 3J) in the dataset layout, fps) from one BVH file."""
    pybvh = _pybvh()
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            raw = f.read()
    except OSError as err:
        raise PVREDError(f"{path}: cannot be read ({err.strerror or err})") from None
    text = _joint_positions_as_offsets(raw, path)
    try:
        with warnings.catch_warnings(), tempfile.TemporaryDirectory() as folder:
            warnings.simplefilter("ignore")
            if text is not None:  # pybvh reads files: the rewritten text goes through a temporary one
                rewritten = os.path.join(folder, os.path.basename(path))
                write_text(rewritten, text)
            bvh = pybvh.read_bvh_file(path if text is None else rewritten, world_up="+y")
    except (ValueError, IndexError, KeyError, OSError) as err:
        raise PVREDError(f"{path}: not a readable BVH file ({err})") from None
    joints = [n for n in bvh.nodes if not n.is_end_site()]
    names = tuple(n.name for n in joints)
    index = {n.name: i for i, n in enumerate(joints)}
    parents = tuple(-1 if n.parent is None else index[n.parent.name] for n in joints)
    offsets = np.array([n.offset for n in joints], dtype=np.float64)
    offsets[0] = 0.0  # the root's offset is its rest position; the clip carries the position
    orders = ["".join(n.rot_channels) for n in joints]
    R = pybvh.rotations.euler_to_rotmat(bvh.joint_angles, orders)  # (T, J, 3, 3), column vectors
    root_positions = np.asarray(bvh.root_pos, dtype=np.float64)
    if _stands_along_z(offsets, parents):  # the same body in Y-up axes: every frame turned by Z_UP_TO_Y_UP
        offsets, root_positions = offsets @ Z_UP_TO_Y_UP.T, root_positions @ Z_UP_TO_Y_UP.T
        R = Z_UP_TO_Y_UP @ R @ Z_UP_TO_Y_UP.T
    if units_to_meters is None:
        units_to_meters = guess_units(offsets, parents)
    skel = skeletons.Skeleton(name or os.path.splitext(os.path.basename(path))[0], names, parents, offsets,
                              float(units_to_meters), "y", "absolute")
    skel.validate()
    e = -rotations.rotmat_to_expmap(R)
    clip = np.concatenate([root_positions, e.reshape(len(e), -1)], axis=1)
    if not np.all(np.isfinite(clip)):
        raise PVREDError(f"{path}: NaN or infinite values in the motion")
    return skel, clip, 1.0 / bvh.frame_time


# Blender's axes (Z up) to the BVH convention's (Y up): the inverse of the datasets' turn into Blender
Z_UP_TO_Y_UP = skeletons.DATASET_TO_BLENDER.T


def _rest_positions(offsets, parents):
    pos = np.zeros_like(offsets)
    for j, p in enumerate(parents):
        if p >= 0:
            pos[j] = pos[p] + offsets[j]
    return pos


def _stands_along_z(offsets, parents):
    """Whether the rest pose is taller along Z than along Y (a Z-up file)."""
    extent = np.ptp(_rest_positions(offsets, parents), axis=0)
    return extent[2] > 1.5 * extent[1]


def _joint_positions_as_offsets(text, path):
    """The BVH text with the position channels of non-root joints taken out, each joint's OFFSET
    set to their value, or None where there are none. Blender's exporter writes them for every
    bone not connected to its parent, holding its offset plus any pose translation (its importer
    reads them so); pybvh models positions on the root only. Channels that move are refused."""
    lines = text.splitlines()
    try:
        motion = next(i for i, line in enumerate(lines) if line.strip().upper() == "MOTION")
        n_frames = int(lines[motion + 1].split(":")[1])
    except (StopIteration, IndexError, ValueError):
        return None  # not this function's to judge: pybvh names what is wrong
    specs, offset_line, root, column = [], None, False, 0
    for i, line in enumerate(lines[:motion]):
        tokens = line.split()
        if tokens and tokens[0] in ("ROOT", "JOINT"):
            root, name = tokens[0] == "ROOT", tokens[1] if len(tokens) > 1 else "?"
        elif tokens and tokens[0] == "OFFSET":
            offset_line = i
        elif tokens and tokens[0] == "CHANNELS":
            names = tokens[2:]
            specs.append((i, offset_line, root, name, names, column))
            column += len(names)
    moved = [s for s in specs if not s[2] and any(c.lower().endswith("position") for c in s[4])]
    if not moved:
        return None
    try:
        rows = np.array([[float(v) for v in lines[motion + 3 + f].split()] for f in range(n_frames)])
    except (IndexError, ValueError):
        return None
    if rows.ndim != 2 or rows.shape[1] != column:
        return None
    # "never change": within 0.01% of the longest offset (the exporter's float32 rounding is ~1e-5)
    scale = max([abs(float(v)) for line in lines[:motion] if line.split()[:1] == ["OFFSET"]
                 for v in line.split()[1:4]] + [1e-9])
    dropped = []
    for line_i, offset_i, _, name, names, start in moved:
        cols = {c.lower()[0]: start + k for k, c in enumerate(names) if c.lower().endswith("position")}
        values = rows[:, list(cols.values())]
        if np.ptp(values, axis=0).max() > 1e-4 * scale:
            raise PVREDError(f"{path}: joint {name} moves by its position channels (only the root may): export "
                             "with Blender's 'Root Translation Only', or key the bone's translation away")
        offset = [float(v) for v in lines[offset_i].split()[1:4]]
        for axis, col in cols.items():
            offset["xyz".index(axis)] = float(rows[:, col].mean())
        indent = lines[offset_i][:len(lines[offset_i]) - len(lines[offset_i].lstrip())]
        lines[offset_i] = indent + "OFFSET " + " ".join(f"{v:.6f}" for v in offset)
        kept = [c for c in names if not c.lower().endswith("position")]
        indent = lines[line_i][:len(lines[line_i]) - len(lines[line_i].lstrip())]
        lines[line_i] = indent + f"CHANNELS {len(kept)} " + " ".join(kept)
        dropped += list(cols.values())
    keep = np.setdiff1d(np.arange(column), dropped)
    for f in range(n_frames):
        lines[motion + 3 + f] = " ".join(f"{v:.6f}" for v in rows[f, keep])
    return "\n".join(lines) + "\n"


def guess_units(offsets, parents):
    """Metres per BVH unit, guessed from the rest height (a body is about 1.7 m): metres or
    centimetres when the height fits them, else whatever makes the body 1.7 m (--bvh-units overrides)."""
    height = float(np.ptp(_rest_positions(offsets, parents)[:, 1]))
    if height <= 0:
        return 1.0
    for unit in (1.0, 0.01):
        if 0.8 <= height * unit <= 2.5:
            return unit
    return 1.7 / height


def write_bvh(path, skeleton, clip, fps, names=None, order="ZYX", end_sites=True):
    """Write a dataset clip (T, columns; absolute root) as BVH, atomically.

    names: {joint: BVH name}; leaf joints not in it become End Sites (if end_sites), other joints
    keep their own names. order: the rotation channel order of every joint ("ZYX" = the CMU
    conversions' Zrotation Yrotation Xrotation).
    """
    pybvh = _pybvh()
    if len(order) != 3 or set(order) != set("XYZ"):
        raise PVREDError(f"rotation order must be three distinct axes such as ZYX, got {order!r}")
    clip = np.asarray(clip, dtype=np.float64)
    if clip.ndim != 2 or clip.shape[1] != skeleton.n_columns:
        raise PVREDError(f"clip has shape {clip.shape}, expected (frames, {skeleton.n_columns})")
    if skeleton.root_rotation != "absolute":
        raise PVREDError(f"the {skeleton.name} clips store root increments: "
                         "convert them with rootmotion.absolute_root first")
    names = names or {}
    leaf_end = {j for j in range(skeleton.n_joints) if not skeleton.children(j) and j > 0
                and skeleton.joint_names[j] not in names and end_sites}
    e = clip[:, 3:].reshape(len(clip), skeleton.n_joints, 3)
    R = rotations.expmap_to_rotmat(-e)
    angles = np.degrees(np.unwrap(pybvh.rotations.rotmat_to_euler(R, order), axis=0))
    channels = " ".join(f"{a}rotation" for a in order)
    lines = ["HIERARCHY"]
    motion_joints = []

    def emit(j, depth):
        pad = "  " * depth
        off = " ".join(f"{v:.6f}" for v in (skeleton.offsets[j] if j > 0 else np.zeros(3)))
        if j in leaf_end:
            lines.extend([f"{pad}End Site", f"{pad}{{", f"{pad}  OFFSET {off}", f"{pad}}}"])
            return
        label = names.get(skeleton.joint_names[j], skeleton.joint_names[j])
        lines.append(f"{pad}{'ROOT' if j == 0 else 'JOINT'} {label}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {off}")
        lines.append(f"{pad}  CHANNELS {'6 Xposition Yposition Zposition ' if j == 0 else '3 '}{channels}")
        motion_joints.append(j)
        for c in skeleton.children(j):
            emit(c, depth + 1)
        lines.append(f"{pad}}}")

    emit(0, 0)
    lines += ["MOTION", f"Frames: {len(clip)}", f"Frame Time: {1.0 / fps:.8f}"]
    for t in range(len(clip)):
        row = [clip[t, :3]] + [angles[t, j] for j in motion_joints]
        lines.append(" ".join(f"{v:.6f}" for v in np.concatenate(row)))
    write_text(path, "\n".join(lines) + "\n")


def load_bvh_dir(folder, units_to_meters=None):
    """(Skeleton, [(file name, clip, fps)]) of every .bvh in a folder; they must share one skeleton."""
    if not os.path.isdir(folder):
        raise PVREDError(f"{folder}: no such folder")
    files = sorted(f for f in os.listdir(folder) if f.lower().endswith(".bvh"))
    if not files:
        raise PVREDError(f"{folder}: no .bvh files")
    name = os.path.basename(os.path.normpath(folder))
    skel, out = None, []
    for f in files:
        s, clip, fps = read_bvh(os.path.join(folder, f), name, units_to_meters)
        if skel is None:
            skel = s
        elif s.joint_names != skel.joint_names or s.parents != skel.parents:
            raise PVREDError(f"{f}: its skeleton differs from {files[0]}'s (all BVH files of a folder must share one)")
        out.append((f, clip, fps))
    return skel, out
