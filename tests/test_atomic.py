import numpy as np
import pytest

from pvred_blender.core import atomic


def test_success_renames_the_temporary_file_into_place(tmp_path):
    target = tmp_path / "out.txt"
    with atomic.atomic_path(target) as temporary:
        assert temporary == str(target) + ".tmp"
        with open(temporary, "w") as f:
            f.write("complete")
        assert not target.exists()  # nothing at the destination until the block ends
    assert target.read_text() == "complete"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_an_exception_leaves_neither_the_target_nor_the_temporary_file(tmp_path):
    target = tmp_path / "out.npz"
    with pytest.raises(RuntimeError):
        with atomic.atomic_path(target, suffix=".tmp.npz") as temporary:
            np.savez(temporary, x=np.zeros(3))  # the suffix ends in .npz: np.savez writes exactly there
            raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []


def test_an_existing_target_survives_a_failed_write(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(ValueError):
        with atomic.atomic_path(target) as temporary:
            with open(temporary, "w") as f:
                f.write("half")
            raise ValueError("bad data")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_write_text_replaces_the_whole_file(tmp_path):
    target = tmp_path / "notes.txt"
    target.write_text("old and longer")
    assert atomic.write_text(target, "new\n") == str(target)
    assert target.read_text() == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]
