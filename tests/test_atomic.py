"""rcdpr.atomic: the one atomic-output helper of every writer."""

import os
import stat

import pytest

from rcdpr.atomic import atomic_path, atomic_write_text


def test_success_replaces_target_with_umask_mode(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    old = os.umask(0o027)
    try:
        atomic_write_text(target, "new\r\n")
    finally:
        os.umask(old)
    assert target.read_bytes() == b"new\r\n"  # newlines as given
    assert stat.S_IMODE(target.stat().st_mode) == 0o640  # 0o666 & ~umask, not mkstemp's 0600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_failure_leaves_target_untouched_and_no_temporary(tmp_path):
    target = tmp_path / "out.npz"
    target.write_text("old")
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_path(target, ".npz") as tmp:
            assert os.path.dirname(tmp) == str(tmp_path) and tmp.endswith(".npz")
            with open(tmp, "w") as fh:
                fh.write("half")
            raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.npz"]


def test_make_parents(tmp_path):
    target = tmp_path / "a" / "b" / "c.txt"
    with atomic_path(target, make_parents=True) as tmp:
        with open(tmp, "w") as fh:
            fh.write("x")
    assert target.read_text() == "x"
