"""Two separate processes exchange an rcdpr_msgs message and a service call over loopback."""

import json
from pathlib import Path

import pytest

PEERS = Path(__file__).parent / "peers"

pytestmark = pytest.mark.ros


def test_message_and_service_across_processes(procs):
    procs.python("server", str(PEERS / "config_server.py"))
    procs.wait_for_log("server", "config_server ready")
    client = procs.python("client", str(PEERS / "config_client.py"))
    assert client.wait(60) == 0, procs.log("client")
    line = [ln for ln in procs.log("client").splitlines() if ln.startswith("RESULT ")][-1]
    result = json.loads(line[len("RESULT "):])
    # service: a good request gets the computed configuration ...
    assert result["7"]["error_code"] == 0
    assert result["7"]["exit_points"] == [[7.0, float(c), 0.5 * c] for c in range(8)]
    # ... and a bad one an error code and message, while the server keeps serving
    assert result["5000"]["error_code"] == 402    # INDEX_OUT_OF_RANGE
    assert "out of range" in result["5000"]["error_msg"]
    # latched (transient-local) message published before the client existed
    assert result["changes"] == [{"cable": 3, "from_x": 1.25, "to_x": -1.5}]
    assert procs.stop("server") in (0, -2, 130)


def test_processes_use_loopback_and_private_domain(procs, ros_domain_id):
    assert procs.env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert procs.env["ROS_DOMAIN_ID"] == str(ros_domain_id)
    assert 1 <= ros_domain_id <= 100
