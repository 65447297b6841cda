"""Atomic file writes: a file is written beside its destination and renamed into place.

os.replace is atomic on one file system, so a reader (or a crash) never sees a partial file at
the destination: it is either the old file, the complete new one, or absent. The temporary name
is the destination plus a suffix, so that writers which choose the format from the name (np.save,
np.savez, matplotlib's savefig) can be given a suffix with the right extension.
"""
import contextlib
import os


@contextlib.contextmanager
def atomic_path(path, suffix=".tmp"):
    """Yield a temporary path (path + suffix, same folder) to write; on leaving the block without
    an exception it replaces `path`, on an exception it is removed and `path` stays untouched."""
    path = os.fspath(path)
    temporary = path + suffix
    try:
        yield temporary
        os.replace(temporary, path)
    finally:
        # after a successful replace the temporary name is gone; otherwise nothing of it remains
        if os.path.exists(temporary):
            os.remove(temporary)


def write_text(path, text, suffix=".tmp", encoding="utf-8"):
    """Write a whole text file atomically."""
    with atomic_path(path, suffix) as temporary:
        with open(temporary, "w", encoding=encoding) as f:
            f.write(text)
    return os.fspath(path)
