"""The ROS domain id of ``make demo`` and ``make docker-test`` (``scripts/ros-domain.sh``).

Fast DDS opens the RTPS default ports of a domain id ``D``: ``7400 + 250 D`` (discovery
multicast), ``+ 1`` (user multicast), ``+ 10 + 2p`` and ``+ 11 + 2p`` (discovery / user unicast of
participant ``p``). An id whose ports fall in the kernel's ephemeral range, or above 65535, is
not safe. The checks below recompute that set from the formula and compare it with the script.
"""

from __future__ import annotations

import fcntl
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "scripts" / "ros-domain.sh"
LINUX_EPHEMERAL = (32768, 60999)          # the kernel's default ip_local_port_range
PARTICIPANTS = 20                         # a demo run has fewer than 10


def ephemeral_ranges():
    ranges = {LINUX_EPHEMERAL}
    try:
        lo, hi = map(int, Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split())
        ranges.add((lo, hi))
    except (OSError, ValueError):
        pass
    return ranges


def ports(d: int, participants: int = PARTICIPANTS) -> list[int]:
    base = 7400 + 250 * d
    return [base, base + 1] + [base + off + 2 * p for p in range(participants) for off in (10, 11)]


def safe(d: int, ephemeral=LINUX_EPHEMERAL) -> bool:
    lo, hi = ephemeral
    return all(q <= 65535 and not lo <= q <= hi for q in ports(d))


def bash(snippet: str, tmp_path) -> subprocess.CompletedProcess:
    env = {**os.environ, "RCDPR_DOMAIN_LOCK_DIR": str(tmp_path)}
    return subprocess.run(["/bin/bash", "-c", f". {SCRIPT}\n{snippet}"], env=env,
                          capture_output=True, text=True, timeout=60)


def test_the_safe_ids_are_those_of_the_port_formula(tmp_path):
    ids = " ".join(str(d) for d in range(0, 300))
    res = bash(f"for d in {ids} -1 x 1e2 ''; do ros_domain_is_safe \"$d\" && echo \"$d\"; done",
               tmp_path)
    said = {int(x) for x in res.stdout.split()}
    assert said == {d for d in range(300) if safe(d)}
    assert said == set(range(0, 102)) | set(range(215, 233))


def test_every_claimed_id_is_safe_distinct_and_not_a_test_id(tmp_path):
    res = bash("for k in $(seq 18); do claim_ros_domain && echo \"$RCDPR_DOMAIN\"; done\n"
               "claim_ros_domain || echo none-left", tmp_path)
    got = res.stdout.split()
    assert got[-1] == "none-left"                        # all 18 held by this shell
    ids = [int(x) for x in got[:-1]]
    assert len(ids) == len(set(ids)) == 18
    for ephemeral in ephemeral_ranges():
        assert all(safe(d, ephemeral) for d in ids), (ids, ephemeral)
    assert not set(ids) & set(range(1, 101))             # tests/rosutil.py claims 1..100


def test_an_id_held_by_another_process_is_skipped(tmp_path):
    held = []
    for d in range(215, 232):                             # leave only 232 free
        fh = open(tmp_path / f"rcdpr-ros-domain-{d}.lock", "w")
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        held.append(fh)
    try:
        res = bash("claim_ros_domain && echo \"$RCDPR_DOMAIN\"", tmp_path)
        assert res.stdout.split() == ["232"]
    finally:
        for fh in held:
            fh.close()


@pytest.mark.parametrize("script", ["demo.sh", "docker-test.sh"])
def test_the_demo_and_the_container_test_take_their_id_from_it(script):
    text = (ROOT / "scripts" / script).read_text()
    assert '. "$root/scripts/ros-domain.sh"' in text and "claim_ros_domain" in text
    assert "ROS_DOMAIN_ID:-$((" not in text and "seq 0 17" not in text  # no scheme of their own


def test_the_terminal_gets_the_steps_but_not_the_once_a_second_progress(tmp_path):
    text = (ROOT / "scripts" / "demo.sh").read_text()
    start = text.index("progress() {")
    func = text[start:text.index("\n}\n", start) + 3]
    lines = ["[INFO] [1797391518.408836325] [rcdpr_cell_controller]: requesting a plan for x",
             "[INFO] [1797391530.084666169] [rcdpr_cell_controller]: step 1/2 point 150/449: "
             "reconfiguration 1/2, configuration 59 -> 61, 3 cables move",
             "[INFO] [1797391530.085446030] [rcdpr_cell_controller]: step 1/2 point 150/449: "
             "waiting for ack",
             "[INFO] [1797391531.533280830] [rcdpr_cell_controller]: step 1/2 point 155/449: moving",
             "[WARN] [1797391531.6] [rcdpr_cell_controller]: a warning stays as it is",
             "cell controller summary: task t on x"]
    res = subprocess.run(["/bin/bash", "-c", f"{func}\nprogress"], input="\n".join(lines) + "\n",
                         capture_output=True, text=True, timeout=30)
    assert res.stdout.splitlines() == [
        "cell controller: requesting a plan for x",
        "cell controller: step 1/2 point 150/449: reconfiguration 1/2, configuration 59 -> 61, "
        "3 cables move",
        lines[4], lines[5]]
