"""A user's own 12-cable cell over ROS with one setting: ``rcdpr bringup --with-drivers --robot
CELL.yaml``, then the stock cell controller ``--case CELL.yaml`` plans and executes it.

The cell is the shared 12-cable example cell (examples/cells/cell12: an L-shaped STL machine
and a cabinet) with small settings (tests/cellutil.py, ``write_small_cell12``: 4 of its
configurations, 20 points of its path), copied as a user keeps it: a YAML and the STL beside it
in the user's own directory, not a bundled case. It is named once, on the bringup command
line: every node runs on it (the feasibility and planner nodes resolve the controller's
``--case`` inside the cell's directory, which ``--robot`` added to their ``data_dirs``; the
executor and both simulated drivers read the same robot). The costs then agree across every
output, in the same names and units (``rcdpr.planning.costs.REPORTED_COSTS``: ``mu3_mm`` in
millimetres, ``mu5`` and ``mu5_paper``): the ROS message (the cell controller's summary), the
plan files the controller writes from the message, the plan files and the table of
``rcdpr plan`` on the same cell.
"""

from __future__ import annotations

import json
import signal

import pytest

from cellutil import write_cell12, write_small_cell12
from rcdpr.planning.costs import REPORTED_COSTS

pytestmark = pytest.mark.ros

#: the exact planner for mu2: one reconfiguration (4 pulleys move) on this cell (measured)
SETTINGS = ["--planner", "exact", "--h1", "1", "--h2", "0.0"]


def test_bringup_robot_runs_a_users_12_cable_cell_end_to_end(procs, tmp_path, capsys):
    cell = write_small_cell12(tmp_path / "my-cells")
    cache, bags, out = tmp_path / "maps", tmp_path / "bags", tmp_path / "out"
    procs.python("bringup", "-m", "rcdpr", "bringup", "--with-drivers", "--robot", str(cell),
                 "-p", f"feasibility_node.cache_dir={cache}", "-p", "feasibility_node.workers=1",
                 "-p", f"planner_node.cache_dir={cache}", "-p", f"rcdpr_executor.bag_dir={bags}",
                 "-p", "rcdpr_sim_pulley_driver.delay=0.05", "--stop-timeout", "5")
    for line in ("feasibility_node ready", "planner_node ready", "executor ready",
                 "sim pulley driver ready", "sim winch driver connected"):
        procs.wait_for_log("bringup", line, timeout=120.0)
    log = procs.log("bringup")
    assert f"robot {cell}" in log
    # every node on the user's robot: the executor and the winch driver say so
    assert "executor ready: robot cell12-small (12 cables" in log
    assert "sim winch driver ready (12 cables" in log
    cc = procs.python("cc", "-m", "rcdpr_planner.cell_controller", "--case", str(cell),
                      "--objective", "mu2", *SETTINGS, "--task-id", "cell12", "--out", str(out),
                      "--supports-along-path", "0,0,0.3")     # as the demo: the hand-over pose
                      # needs a support (the plan's reconfiguration is flagged "supported")
    assert cc.wait(180) == 0, procs.log("cc") + procs.log("bringup")[-3000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["outcome"] == "succeeded" and s["n_points"] == 20, s
    assert s["steps_done"] == s["n_steps"] and s["last_point"] == 19
    assert s["n_reconfigurations"] >= 1 and s["exit_point_changes"] >= 1, s
    assert procs.stop("bringup", signal.SIGINT, timeout=30.0) == 0
    log = procs.log("bringup")
    # the winch driver checked the 12 cables of this robot against its own kinematics
    acks = [ln for ln in log.splitlines() if "rcdpr_sim_pulley_driver" in ln and "ack task=" in ln]
    moves = [a for a in acks if "cable=255" not in a]      # 255: the step 0 request (no move)
    assert len(moves) == s["exit_point_changes"] and all("success=True" in a for a in acks), acks
    stats = [ln for ln in log.splitlines() if "winch stats" in ln]
    assert stats and "mismatches=0 " in stats[-1] and "checked=0 " not in stats[-1], stats[-3:]

    # the same numbers, names and units in the message (summary), the plan files written from
    # it, and `rcdpr plan` (table and plan files) on the same cell and settings
    from rcdpr.cli import main
    cli_out = tmp_path / "cli"
    capsys.readouterr()
    assert main(["plan", str(cell), "--cost", "mu2", *SETTINGS, "--cache-dir", str(cache),
                 "--out", str(cli_out)]) == 0
    table = capsys.readouterr().out.splitlines()
    names = [name for name, *_ in REPORTED_COSTS]
    head = next(i for i, ln in enumerate(table) if ln.startswith("mu1 [-]"))
    assert table[head].split("  ")[2] == "mu3_mm [mm]"
    printed = dict(zip(names, table[head + 1].split("  ")))
    ros_files = json.loads((out / "plan.json").read_text())["costs"]
    cli_files = json.loads((cli_out / "plan.json").read_text())["costs"]
    assert {"mu3_mm", "mu5", "mu5_paper"} <= set(s["costs"]) and "mu3" not in s["costs"]
    for name in names:
        assert s["costs"][name] == pytest.approx(cli_files[name], rel=1e-12), name
        assert ros_files[name] == pytest.approx(cli_files[name], rel=1e-12), name
        want = str(cli_files[name]) if name == "mu1" else f"{cli_files[name]:.4g}"
        assert printed[name] == want, (name, table[head:head + 2])
    assert 1e-3 < cli_files["mu3_mm"] < 100.0          # millimetres, not metres
    assert cli_files["mu5"] > 1.5 * cli_files["mu5_paper"]   # two definitions, two names


def test_no_plan_over_ros_names_the_mesh_in_fields(procs, client, tmp_path):
    """The planner node answers a cell blocked by an STL gantry with NO_PLAN whose fields (not
    only the text) name the points, the constraint, the gantry and its cables."""
    from clientlib import case
    from rcdpr_msgs.srv import PlanReconfiguration

    cell = write_cell12(tmp_path / "blocked", blocked=True)
    procs.python("bringup", "-m", "rcdpr", "bringup", "--robot", str(cell),
                 "-p", f"feasibility_node.cache_dir={tmp_path / 'maps'}",
                 "-p", "feasibility_node.workers=1",
                 "-p", f"planner_node.cache_dir={tmp_path / 'maps'}", "--stop-timeout", "5")
    for line in ("feasibility_node ready", "planner_node ready"):
        procs.wait_for_log("bringup", line, timeout=120.0)
    resp = client.plan(problem=case(cell.name), objective="mu1", planner="paper", h1=1, h2=0.05,
                       timeout=300.0)        # a name relative to the cell's directory (data_dirs)
    assert resp.error_code == PlanReconfiguration.Response.NO_PLAN, resp.error_msg
    # error_msg is the message on one line (rcdpr_ros.errors: bounded); the fields have it all
    assert resp.error_msg.startswith("no plan: path points (0-based) 0-15: no feasible "
                                     "configuration (environment_collision) ")
    assert "responsible: 'gantry' (mesh 1)" in resp.error_msg
    why = resp.no_plan
    assert list(why.unreachable_points) == [0, 15] and not list(why.threshold_points)
    assert why.failing_constraints[0] == "environment_collision"
    assert why.failing_shares[0] == pytest.approx(1.0)
    assert why.culprit_objects[0] == "gantry" and why.culprit_object_indices[0] == 1
    assert why.culprit_poses[0] == 4 * 16                    # every configuration, every point
    assert {0, 1, 2, 3} <= set(why.culprit_cables)
    assert why.suggested_h1 == 0 and why.more.startswith("rcdpr map ")
