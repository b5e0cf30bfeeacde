"""`make setup` stops at once, with a message saying what it needs, on a bad toolchain; the
build output goes to a log file, the terminal gets one line per stage."""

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


def _real_python():
    """The real CPython 3.11 behind any venv or pyenv shim."""
    return os.path.join(sys.base_prefix, "bin", "python3.11")


def test_missing_python_headers_name_python3_dev(tmp_path):
    # a CPython 3.11 whose include directory has no Python.h (Debian without python3-dev)
    fake = tmp_path / "python3.11"
    fake.write_text("#!/bin/sh\n"
                    "case \"$2\" in *sysconfig*) echo /nonexistent/include/python3.11 ;;\n"
                    f"*) exec {_real_python()} \"$@\" ;; esac\n")
    fake.chmod(0o755)
    proc = _run({**os.environ, "PYTHON": str(fake)}, tmp_path)
    assert proc.returncode == 1
    assert "/nonexistent/include/python3.11/Python.h" in proc.stderr
    assert "apt-get install python3-dev" in proc.stderr


def test_the_real_interpreter_passes_the_header_check(tmp_path):
    # the check is not a test that cannot fail: with the real headers it lets setup go on
    # (to the next check, which a PATH without cmake stops)
    bin_dir = _bin_dir(tmp_path, ["dirname", "cat", "sha256sum", "cut"])
    env = {"PATH": str(bin_dir), "HOME": os.environ.get("HOME", "/tmp"), "PYTHON": _real_python()}
    proc = _run(env, tmp_path)
    assert proc.returncode == 1 and "Python.h" not in proc.stderr
    assert "'cmake' is missing" in proc.stderr


def test_build_output_goes_to_the_log_with_one_line_per_stage(tmp_path):
    # a venv is created (stage 1), then pip finds no package (stage 2 fails): no index, no
    # config (so no find-links), nothing is downloaded
    log = tmp_path / "setup.log"
    env = {**os.environ, "PYTHON": _real_python(), "VENV": str(tmp_path / "venv"),
           "PIP_CONFIG_FILE": os.devnull, "PIP_NO_INDEX": "1", "RCDPR_SETUP_LOG": str(log)}
    env.pop("RCDPR_SETUP_VERBOSE", None)
    proc = subprocess.run(["/bin/bash", str(SETUP)], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 1
    out = proc.stdout.splitlines()
    assert len(out) == 1 and "venv (" in out[0] and "ok (" in out[0] and out[0].endswith(
        f"log: {log}"), proc.stdout
    err = proc.stderr.splitlines()
    assert err[0] == (f"setup: error: pinned packages (requirements.txt) failed (exit 1); the "
                      f"last lines of {log}:")
    assert any("No matching distribution found" in ln for ln in err[1:])   # the log's tail
    text = log.read_text()
    assert "## pinned packages (requirements.txt)" in text and "No matching distribution" in text
    assert "Requirement already satisfied: pip" in text                # pip's noise is there,
    assert "Requirement already satisfied" not in proc.stdout          # not on the terminal
