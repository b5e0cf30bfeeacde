"""Fixtures of the ROS integration tests (each node in its own process, loopback only)."""

import os
import sys
from pathlib import Path

import pytest

if os.environ.get("RCDPR_REQUIRE_ROS"):
    import rclpy  # noqa: F401  (make test: a missing ROS environment is a failure, not a skip)
else:
    pytest.importorskip("rclpy", reason="ROS 2 environment not active; run through `make test`")

from rosutil import ProcessGroup, claim_domain_id, ros_env  # noqa: E402


@pytest.fixture(scope="session")
def ros_domain_id():
    return claim_domain_id()


@pytest.fixture
def procs(ros_domain_id, tmp_path):
    """A ProcessGroup whose children share this run's domain id; all killed at teardown."""
    with ProcessGroup(ros_env(ros_domain_id), tmp_path / "logs") as group:
        yield group


@pytest.fixture
def client(procs, monkeypatch):
    """An in-process :class:`clientlib.RosClient` on the domain of ``procs``; closed at teardown."""
    peers = str(Path(__file__).parent / "peers")
    if peers not in sys.path:
        sys.path.insert(0, peers)
    from clientlib import RosClient
    for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE"):
        monkeypatch.setenv(k, procs.env[k])
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    c = RosClient()
    yield c
    c.close()
