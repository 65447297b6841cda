"""Run numpy's OpenBLAS single-threaded around the engine's small matrix-vector products.

At batch 1 each product is ~1 MFLOP: OpenBLAS threads only add synchronisation, and when the
cores are busy (a render, a training run) they wait for the scheduler. Measured in the bpy 5.0
module's numpy (OpenBLAS 0.3.23) with both cores loaded: 4.8 ms per 512x1536 product with its
threads, 0.05 ms with one (BENCHMARKS.md). Best effort: where no OpenBLAS is found this does nothing.
"""
import contextlib
import ctypes
import glob
import os

import numpy as np

_libs = None


def _openblas():
    global _libs
    if _libs is None:
        paths = set(glob.glob(os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs", "*openblas*")))
        try:
            with open("/proc/self/maps") as f:
                paths |= {line.split()[-1] for line in f if "openblas" in line and line.split()[-1].startswith("/")}
        except OSError:
            pass
        _libs = []
        for path in sorted(paths):
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            for suffix in ("64_", ""):
                get = getattr(lib, "openblas_get_num_threads" + suffix, None)
                put = getattr(lib, "openblas_set_num_threads" + suffix, None)
                if get is not None and put is not None:
                    _libs.append((get, put))
                    break
    return _libs


@contextlib.contextmanager
def single_threaded():
    libs = _openblas()
    before = [get() for get, _ in libs]
    for _, put in libs:
        put(1)
    try:
        yield
    finally:
        for (_, put), n in zip(libs, before):
            put(n)
