"""Helpers for tests that run ROS 2 nodes in separate processes.

* Every process gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (no packet leaves loopback; a
  single process without it would multicast) and the test run's own ``ROS_DOMAIN_ID``.
* The domain id is claimed with an exclusive ``fcntl`` lock on ``/tmp/rcdpr-ros-domain-<id>.lock``,
  so parallel test runs on one machine never share a domain, and leftover processes of an
  earlier run (which hold no lock) are the only possible company — they are killed by the
  ``ProcessGroup`` clean-up below.
* :class:`ProcessGroup` starts each child in its own session and kills the whole process group
  on exit, also when the test fails.
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
_LOCKS = []


def claim_domain_id(first: int = 1, last: int = 100) -> int:
    """Lock and return a ROS domain id that no other test run on this machine holds."""
    start = os.getpid() % (last - first + 1)
    for k in range(last - first + 1):
        did = first + (start + k) % (last - first + 1)
        fh = open(f"/tmp/rcdpr-ros-domain-{did}.lock", "w")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        _LOCKS.append(fh)  # held until the test process exits
        return did
    raise RuntimeError("no free ROS domain id in [%d, %d]" % (first, last))


def ros_env(domain_id: int, **extra) -> dict:
    """Environment for a child process: this one's, with discovery pinned to loopback."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["PYTHONUNBUFFERED"] = "1"
    env.update({k: str(v) for k, v in extra.items()})
    return env


class ProcessGroup:
    """Start child processes and make sure every one of them is gone afterwards."""

    def __init__(self, env: dict, log_dir: Path):
        self.env = env
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.procs: list[tuple[str, subprocess.Popen]] = []

    def start(self, name: str, args: list[str]) -> subprocess.Popen:
        out = open(self.log_dir / f"{name}.log", "w")
        proc = subprocess.Popen(
            args, env=self.env, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True, cwd=str(ROOT))
        self.procs.append((name, proc))
        return proc

    def python(self, name: str, *args: str) -> subprocess.Popen:
        return self.start(name, [sys.executable, *args])

    def log(self, name: str) -> str:
        path = self.log_dir / f"{name}.log"
        return path.read_text() if path.exists() else ""

    def wait_for_log(self, name: str, text: str, timeout: float = 30.0) -> str:
        """Wait until ``text`` appears in the log of ``name``; fail with the log otherwise."""
        deadline = time.monotonic() + timeout
        proc = dict(self.procs)[name]
        while time.monotonic() < deadline:
            log = self.log(name)
            if text in log:
                return log
            if proc.poll() is not None:
                raise AssertionError(f"{name} exited with {proc.returncode} before printing "
                                     f"{text!r}; its log:\n{self.log(name)}")
            time.sleep(0.05)
        raise AssertionError(f"{name} did not print {text!r} within {timeout} s; log:\n"
                             f"{self.log(name)}")

    def stop(self, name: str, sig=signal.SIGINT, timeout: float = 10.0) -> int:
        proc = dict(self.procs)[name]
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                pass
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(5)
        return proc.returncode

    def close(self):
        for name, proc in self.procs:
            if proc.poll() is None:
                self.stop(name, signal.SIGTERM, timeout=5.0)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def assert_parameters_described(node, min_count: int = 1) -> set:
    """Every parameter ``node`` declared has a description, its declared type, and, when it is a
    number, a unit in brackets (``[s]``, ``[N]``, ``[-]``) and one range (integers in steps of 1).

    The one check of the parameter-declaration rule for every node test; returns the names.
    """
    from rcl_interfaces.msg import ParameterType as T

    python_type = {T.PARAMETER_BOOL: bool, T.PARAMETER_INTEGER: int, T.PARAMETER_DOUBLE: float,
                   T.PARAMETER_STRING: str, T.PARAMETER_STRING_ARRAY: list,
                   T.PARAMETER_DOUBLE_ARRAY: list, T.PARAMETER_INTEGER_ARRAY: list}
    names = set(node._parameters) - {"use_sim_time", "start_type_description_service"}
    assert len(names) >= min_count, (node.get_name(), sorted(names))
    import re

    for d in node.describe_parameters(sorted(names)):
        where = (node.get_name(), d.name)
        assert d.description.strip(), where
        assert isinstance(node.get_parameter(d.name).value, python_type[d.type]), where
        if d.type in (T.PARAMETER_INTEGER, T.PARAMETER_DOUBLE):
            assert re.search(r"\[[^\]]+\]", d.description), where          # a unit
        if d.type == T.PARAMETER_INTEGER:
            assert len(d.integer_range) == 1 and d.integer_range[0].step == 1, where
        if d.type == T.PARAMETER_DOUBLE:
            assert len(d.floating_point_range) == 1, where
    return names
