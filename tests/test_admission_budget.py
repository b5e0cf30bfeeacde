"""The memory budget: the tightest of the chosen budget, RLIMIT_AS and the cgroup limit."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from rcdpr import admission

GiB = 2 ** 30


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=120)


def test_rlimit_as_caps_the_budget_and_refuses_the_6gb_probe_map():
    """The 10^6-configuration x 200-point map (9.8 GiB in memory) under ``ulimit -v 6000000``:
    refused before allocating, the message naming RLIMIT_AS and the estimate (it was admitted
    under half the RAM and died with _ArrayMemoryError)."""
    res = _run("""
        import resource
        from rcdpr import admission
        from rcdpr.mapping.engine import CELL_BYTES
        limit = 6_000_000 * 1024
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        soft, left = admission.rlimit_as_headroom()
        assert soft == limit and 0 < left < limit, (soft, left)
        budget = admission.memory_budget()
        assert budget == int(admission.HARD_LIMIT_FRACTION * left) or budget < left, budget
        assert "RLIMIT_AS" in admission.memory_budget_source()
        need = admission.estimate_map_bytes(1_000_000, 200, CELL_BYTES)
        try:
            admission.check_memory("layout.parameters", need, "the feasibility map")
        except admission.AdmissionError as exc:
            print(exc)
        else:
            raise SystemExit("admitted")
    """)
    assert res.returncode == 0, res.stderr
    line = res.stdout.strip()
    assert "9.7 GiB" in line and "RLIMIT_AS" in line and "ulimit -v" in line, line
    assert "\n" not in line


def test_no_rlimit_means_no_rlimit_term():
    res = _run("""
        import resource
        from rcdpr import admission
        resource.setrlimit(resource.RLIMIT_AS, (resource.RLIM_INFINITY, resource.RLIM_INFINITY))
        assert admission.rlimit_as_headroom() is None
        assert not any("RLIMIT_AS" in k for k in admission.memory_budget_terms())
    """)
    assert res.returncode == 0, res.stderr


def _cgroup_v2(tmp_path, limit, current, inactive=0, parent_limit=None):
    tmp_path.mkdir(exist_ok=True)
    (tmp_path / "proc").write_text("0::/user.slice/job\n")
    d = tmp_path / "cg" / "user.slice" / "job"
    d.mkdir(parents=True)
    (d / "memory.max").write_text(f"{limit}\n")
    (d / "memory.current").write_text(f"{current}\n")
    (d / "memory.stat").write_text(f"anon 1\ninactive_file {inactive}\nactive_file 5\n")
    parent = tmp_path / "cg" / "user.slice"
    (parent / "memory.max").write_text(f"{'max' if parent_limit is None else parent_limit}\n")
    (parent / "memory.current").write_text("0\n")
    return str(tmp_path / "cg"), str(tmp_path / "proc"), d


def test_cgroup_v2_limit_less_usage_and_reclaimable_cache(tmp_path, monkeypatch):
    root, proc, d = _cgroup_v2(tmp_path, 4 * GiB, 2 * GiB, inactive=GiB)
    limit, used, where = admission.cgroup_memory(root, proc)
    assert (limit, used) == (4 * GiB, GiB) and where == str(d / "memory.max")
    # a tighter parent wins; "max" is no limit
    root, proc, _ = _cgroup_v2(tmp_path / "b", 4 * GiB, 0, parent_limit=GiB)
    assert admission.cgroup_memory(root, proc)[0] == GiB
    root, proc, _ = _cgroup_v2(tmp_path / "c", "max", 0)
    assert admission.cgroup_memory(root, proc) is None
    # the budget and the refusal
    root, proc, _ = _cgroup_v2(tmp_path / "d", 4 * GiB, 2 * GiB, inactive=GiB)
    monkeypatch.setattr(admission, "CGROUP_ROOT", root)
    monkeypatch.setattr(admission, "PROC_CGROUP", proc)
    monkeypatch.setenv(admission.MEMORY_ENV, "100G")
    assert admission.memory_budget() <= int(0.75 * 3 * GiB)
    with pytest.raises(admission.AdmissionError) as info:
        admission.check_memory("layout.parameters", 2.5 * GiB, "the feasibility map (x)")
    text = str(info.value)
    assert "2.5 GiB" in text and "2.2 GiB" in text and "cgroup limit 4.0 GiB" in text, text


def test_cgroup_v1_memory_controller_and_its_unlimited_value(tmp_path):
    (tmp_path / "proc").write_text("5:cpu,cpuacct:/\n4:memory:/docker/abc\n0::/\n")
    d = tmp_path / "cg" / "memory" / "docker" / "abc"
    d.mkdir(parents=True)
    (d / "memory.limit_in_bytes").write_text(f"{2 * GiB}\n")
    (d / "memory.usage_in_bytes").write_text(f"{GiB}\n")
    (d / "memory.stat").write_text(f"cache 9\ntotal_inactive_file {GiB // 2}\n")
    (tmp_path / "cg" / "memory" / "memory.limit_in_bytes").write_text("9223372036854771712\n")
    assert admission.cgroup_memory(str(tmp_path / "cg"), str(tmp_path / "proc"))[:2] == \
        (2 * GiB, GiB // 2)
    # inside a container the cgroup is the mount root: the path's directories do not exist
    (tmp_path / "proc2").write_text("4:memory:/docker/zzz\n")
    (tmp_path / "cg" / "memory" / "memory.limit_in_bytes").write_text(f"{3 * GiB}\n")
    assert admission.cgroup_memory(str(tmp_path / "cg"), str(tmp_path / "proc2"))[0] == 3 * GiB
    assert admission.cgroup_memory(str(tmp_path / "none"), str(tmp_path / "no-proc")) is None


def test_the_chosen_budget_names_what_to_change(monkeypatch):
    monkeypatch.setattr(admission, "PROC_CGROUP", "/nonexistent")
    monkeypatch.setenv(admission.MEMORY_ENV, "1M")
    with pytest.raises(admission.AdmissionError) as info:
        admission.check_memory("budget", 2 ** 21, "the exact planner")
    assert admission.MEMORY_ENV in str(info.value)
