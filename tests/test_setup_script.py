"""`make setup` stops at once, with a message saying what it needs, on a bad toolchain."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SETUP = ROOT / "scripts" / "setup.sh"


def _run(env, tmp_path):
    env = {**env, "VENV": str(tmp_path / "venv-must-not-be-created")}
    proc = subprocess.run(["/bin/bash", str(SETUP)], env=env, capture_output=True, text=True,
                          timeout=60)
    assert not (tmp_path / "venv-must-not-be-created").exists()
    return proc


def _bin_dir(tmp_path, tools):
    d = tmp_path / "bin"
    d.mkdir()
    for tool in tools:
        target = shutil.which(tool)
        assert target, tool
        (d / tool).symlink_to(target)
    return d


def test_unsupported_interpreter_is_refused(tmp_path):
    fake = tmp_path / "python3.12"
    fake.write_text("#!/bin/sh\necho 'CPython 3.12'\n")
    fake.chmod(0o755)
    proc = _run({**os.environ, "PYTHON": str(fake)}, tmp_path)
    assert proc.returncode == 1
    assert "CPython 3.11 only" in proc.stderr and "CPython 3.12" in proc.stderr


def test_missing_cmake_names_the_debian_package(tmp_path):
    # the real CPython 3.11 behind any venv or pyenv shim, so that it runs with a bare PATH
    py = os.path.join(sys.base_prefix, "bin", "python3.11")
    bin_dir = _bin_dir(tmp_path, ["dirname", "cat", "sha256sum", "cut", "gcc", "g++", "make", "git"])
    (bin_dir / "cc").symlink_to(shutil.which("gcc"))
    (bin_dir / "c++").symlink_to(shutil.which("g++"))
    env = {"PATH": str(bin_dir), "HOME": os.environ.get("HOME", "/tmp"), "PYTHON": py}
    proc = _run(env, tmp_path)
    assert proc.returncode == 1
    assert "'cmake' is missing" in proc.stderr and "apt-get install cmake" in proc.stderr
