"""Reading motion clips in the public exp-map text format (comma-separated, one frame a row).

Pure parsing, no knowledge of folders or datasets: model/data.py builds data sets from it and the
extension reads shipped sample clips with it.
"""
import gzip
import os
import zlib

import numpy as np

from .atomic import atomic_path
from .errors import PVREDError


def read_clip(path, n_columns=None):
    """Read a `.txt` or `.txt.gz` clip as a float64 array (frames, columns).

    Raises PVREDError (one line, naming the file) for a missing or truncated file, rows of unequal
    length, a column count other than `n_columns`, non-numbers or NaN/inf values.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise PVREDError(f"{path}: no such file")
    try:
        if path.endswith(".gz"):
            with gzip.open(path, "rt") as f:
                text = f.read()
        else:
            with open(path, "rt") as f:
                text = f.read()
    except (EOFError, OSError, zlib.error) as err:
        raise PVREDError(f"{path}: cannot be read ({err.__class__.__name__}: {err}); is it truncated?") from None
    except UnicodeDecodeError:
        raise PVREDError(f"{path}: not a text file") from None
    rows = [line for line in text.splitlines() if line.strip()]
    if not rows:
        raise PVREDError(f"{path}: no frames")
    widths = {line.count(",") + 1 for line in rows}
    if len(widths) != 1:
        raise PVREDError(f"{path}: rows have different column counts ({', '.join(map(str, sorted(widths)))})")
    width = widths.pop()
    if n_columns is not None and width != n_columns:
        raise PVREDError(f"{path}: {width} columns, expected {n_columns}")
    try:
        data = np.loadtxt(rows, delimiter=",", dtype=np.float64, ndmin=2)
    except ValueError as err:
        raise PVREDError(f"{path}: not numeric ({str(err).splitlines()[0]})") from None
    bad = ~np.isfinite(data)
    if bad.any():
        frame, col = np.argwhere(bad)[0]
        raise PVREDError(f"{path}: NaN or infinite value at frame {frame}, column {col}")
    return data


def downsample(clip, step=2, phase=0):
    """Every `step`-th frame starting at `phase` (50 fps -> 25 fps with step 2)."""
    return np.ascontiguousarray(clip[phase::step])


def write_clip(path, clip):
    """Write a clip in the same text format (gzip if the name ends with .gz), atomically."""
    path = os.fspath(path)
    opener = gzip.open if path.endswith(".gz") else open
    with atomic_path(path) as temporary, opener(temporary, "wt") as f:
        np.savetxt(f, np.asarray(clip, dtype=np.float64), delimiter=",", fmt="%.9g")
