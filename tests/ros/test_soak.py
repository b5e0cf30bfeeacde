"""Soak test of both nodes ("must show"): 60 s of valid and hostile requests.

Three client processes (``peers/soak_client.py``) send, one request at a time each, for
:data:`SOAK_SECONDS`, the kinds of ``soak_client.kinds()`` in turn: valid plan requests on
tubular-inner (paper planner, exact planner, and the exact planner with the huge budget of D1),
and hostile ones -- ``spacing = 1e-9`` and 100,000 ``SPHERE`` objects (D2) to the planner and
as map goals to the feasibility node, problem files outside ``data_dirs`` (``/etc/passwd``, and
a problem YAML inside them whose ``path:`` names a secrets file outside: D4), a negative
timeout (D10), and, to both nodes, a problem whose mesh file is a zip archive, a 1 M-triangle
``shape_msgs/Mesh`` (its last triangle indexes a missing vertex), a robot of m = 100 cables and
10,000 via points in 5,000 separate segments. The 10 MB kinds (100,000 objects, 1 M triangles)
are sent once per client. While they run, the RSS of both node processes is sampled (psutil, every
0.2 s). Must hold:

* every request is answered (an error code or a plan) within the client's bounded wait;
* each kind gets the expected answer, and the valid requests' plans equal the core's
  (``rcdpr.planning.plan`` on the same problem and map, what ``rcdpr plan`` prints);
* each node stays below :data:`RSS_CEILING` (2 GB) throughout.

The map of tubular-inner is computed here before the nodes start (it is the core's own map for
the expected plans, and it keeps the 60 s about requests, not one map computation): the
feasibility node serves it from its cache and the planner fetches it through the action. All
waits are bounded and fail with the nodes' and clients' logs.
"""

import json
import math
import re
import sys
import threading
import time
import zipfile
from pathlib import Path

import pytest
from rcdpr.planning.costs import REPORTED_COSTS, reported_costs
from test_planner_node import core_plan, start_feasibility, start_planner  # puts peers on path
from test_requests import _copy_case

from rcdpr_msgs.action import ComputeFeasibilityMap  # noqa: E402
from rcdpr_msgs.srv import PlanReconfiguration  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
E, R = PlanReconfiguration.Response, ComputeFeasibilityMap.Result
PEERS = Path(__file__).parent / "peers"
#: Length of the soak [s] and number of client processes.
SOAK_SECONDS, N_CLIENTS = 60.0, 3
#: Stated memory ceiling of each node's resident set [bytes] ("e.g. 2 GB RSS each").
RSS_CEILING = 2 * 10 ** 9
SECRET = "api_token: s3cr3t-t0ken\ndb_password: hunter2\n"
#: What every kind must be answered with: (error codes allowed, text the message must contain).
EXPECTED = {
    "paper": ({E.NONE}, ""), "exact": ({E.NONE}, ""), "huge_budget": ({E.NONE}, ""),
    "tiny_spacing": ({E.INVALID_PROBLEM}, "spacing"),
    "many_objects": ({E.INVALID_PROBLEM}, "100,000 objects"),
    "outside_file": ({E.FILE_NOT_ALLOWED}, "not allowed"),
    "outside_abs": ({E.FILE_NOT_ALLOWED}, "not allowed"),
    "negative_timeout": ({E.INVALID_PARAMETER}, "timeout"),
    "map_tiny_spacing": ({R.INVALID_PROBLEM}, "spacing"),
    "map_many_objects": ({R.INVALID_PROBLEM}, "100,000 objects"),
    "map_outside_file": ({R.FILE_NOT_ALLOWED}, "not allowed"),
    "zip_mesh": ({E.INVALID_PROBLEM}, "is a zip file"),
    "mesh_1m": ({E.INVALID_PROBLEM}, "vertex index 3 out of"),
    "cables_100": ({E.INVALID_PROBLEM}, "100 cables: rcdpr supports 6 to 24"),
    "via_points_10k": ({E.INVALID_PROBLEM}, "not connected: 5000 separate groups"),
    "map_zip_mesh": ({R.INVALID_PROBLEM}, "is a zip file"),
    "map_mesh_1m": ({R.INVALID_PROBLEM}, "vertex index 3 out of"),
    "map_cables_100": ({R.INVALID_PROBLEM}, "100 cables: rcdpr supports 6 to 24"),
    "map_via_points_10k": ({R.INVALID_PROBLEM}, "not connected: 5000 separate groups"),
}


class RssSampler:
    """Peak RSS [bytes] of some processes, sampled every ``period`` [s] in a thread."""

    def __init__(self, pids: dict, period: float = 0.2):
        import psutil
        self.procs = {name: psutil.Process(pid) for name, pid in pids.items()}
        self.peak = {name: 0 for name in pids}
        self.samples = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(period,), daemon=True)

    def _run(self, period):
        while not self._stop.is_set():
            for name, proc in self.procs.items():
                try:
                    self.peak[name] = max(self.peak[name], proc.memory_info().rss)
                except Exception:  # noqa: BLE001 -- a node that died is caught by the test
                    pass
            self.samples += 1
            self._stop.wait(period)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(5.0)
        return False


def _core_digest(plan, n_points):
    """What :func:`clientlib.plan_digest` takes from a plan message, from a core Plan."""
    return {"assignment": [int(a) for a in plan.assignment],
            "steps": [[s.first, s.last, s.config, len(s.changes)]
                      for s in plan.steps],
            "costs": [float(reported_costs(plan.costs)[name]) for name, *_ in REPORTED_COSTS],
            "n_poses": n_points}


def _same(a, b):
    """Digests equal, NaN costs equal to NaN."""
    def norm(d):
        return {**d, "costs": ["nan" if math.isnan(c) else c for c in d["costs"]]}
    return norm(a) == norm(b)


def _evil_case(tmp_path):
    """A problem YAML inside the data dir whose ``path:`` names a secrets file outside it.

    Also writes, inside the data dir, ``zip-mesh.yaml`` (the case with one more object: a mesh
    file ``part.stl`` that is a zip archive inflating to 10 MB, D1) and ``cables-100.yaml`` (the
    case with m = 100 cables, D3).
    """
    data, outside = tmp_path / "data", tmp_path / "outside"
    data.mkdir()
    outside.mkdir()
    (outside / "secrets.yaml").write_text(SECRET)
    evil = _copy_case(data)
    text = evil.read_text()
    evil.write_text(text.replace("path: tubular-inner.path.yaml", "path: ../outside/secrets.yaml"))
    with zipfile.ZipFile(data / "part.stl", "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("part.stl", bytes(10 * 2 ** 20))
    (data / "zip-mesh.yaml").write_text(text.replace(
        "  objects:\n", "  objects:\n    - {type: mesh, name: zipped, file: part.stl}\n", 1))
    anchors = "".join(f"    - [{0.02 * (k % 10) - 0.09:.3f}, {0.02 * (k // 10) - 0.09:.3f}, 0.0]\n"
                      for k in range(100))
    (data / "cables-100.yaml").write_text(
        re.sub(r"  anchors:\n(    - .*\n)+", lambda _m: "  anchors:\n" + anchors, text))
    return data, evil


def test_three_clients_60_s_of_valid_and_hostile_requests(procs, tmp_path):
    sys.path.insert(0, str(PEERS))
    from soak_client import VALID
    from rcdpr.model import load_problem
    problem = load_problem("tubular-inner")
    n_points = problem.discretized_path().n_points
    feas_cache = tmp_path / "feas-cache"
    expected = {}
    for kind, (objective, planner, h1, h2, budget) in VALID.items():
        _fmap, plan = core_plan(problem, feas_cache, objective, planner, h1, h2,
                                None if budget < 0 else budget)
        expected[kind] = _core_digest(plan, n_points)

    data, evil = _evil_case(tmp_path)
    start_feasibility(procs, feas_cache, data_dirs=f"[{data}]")
    start_planner(procs, tmp_path / "planner-cache", data_dirs=f"[{data}]")
    nodes = {name: proc.pid for name, proc in procs.procs}
    outs = [tmp_path / f"soak-{k}.json" for k in range(N_CLIENTS)]
    t0 = time.monotonic()
    with RssSampler(nodes) as rss:
        clients = [procs.python(f"client{k}", str(PEERS / "soak_client.py"), str(k),
                                str(N_CLIENTS), str(SOAK_SECONDS), str(outs[k]), str(evil))
                   for k in range(N_CLIENTS)]
        # the soak, then the last answers (each client's waits are bounded by 120 s)
        limit = t0 + SOAK_SECONDS + 300.0
        while any(c.poll() is None for c in clients) and time.monotonic() < limit:
            for name, proc in procs.procs[:2]:
                assert proc.poll() is None, f"{name} died:\n{procs.log(name)[-3000:]}"
            time.sleep(0.5)
    took = time.monotonic() - t0
    logs = "\n".join(f"--- client{k}\n{procs.log(f'client{k}')[-2000:]}"
                     for k in range(N_CLIENTS))
    assert all(c.poll() == 0 for c in clients), f"clients did not finish cleanly:\n{logs}"

    answers, unanswered = [], []
    for out in outs:
        data = json.loads(out.read_text())
        answers += data["answers"]
        unanswered += data["unanswered"]
    counts = {}
    for kind, code, text, digest, seconds in answers:
        codes, needle = EXPECTED[kind]
        assert code in codes and needle in text, (kind, code, text)
        assert "api_token" not in text and "hunter2" not in text, (kind, text)
        if kind in expected:
            assert _same(digest, expected[kind]), (kind, digest, expected[kind])
        c = counts.setdefault(kind, [0, 0.0, code])
        c[0] += 1
        c[1] = max(c[1], seconds)
    summary = "\n".join(f"  {kind:17s} {n:4d} answered, code {code}, slowest {slow:6.2f} s"
                        for kind, (n, slow, code) in sorted(counts.items()))
    print(f"\nsoak: {N_CLIENTS} clients, {took:.0f} s, {len(answers)} answered, "
          f"{len(unanswered)} unanswered; peak RSS "
          + ", ".join(f"{n} {b / 2 ** 20:.0f} MiB" for n, b in rss.peak.items())
          + f" ({rss.samples} samples)\n{summary}")
    assert not unanswered, unanswered
    assert set(counts) == set(EXPECTED), f"kinds never sent: {set(EXPECTED) - set(counts)}"
    for name, peak in rss.peak.items():
        assert peak < RSS_CEILING, f"{name}: peak RSS {peak / 2 ** 20:.0f} MiB"
    assert rss.samples > SOAK_SECONDS            # the sampler ran throughout
