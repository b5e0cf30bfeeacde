"""Every picture shows every obstacle type, labelled.

One problem with a capsule, a cylinder, a sphere, a box and an STL mesh
(:func:`pictureutil.every_obstacle_cell`); for each picture (render, path, map, plan) the test
asserts by artist id that every object is drawn and labelled, and by pixel colour in the
written PNG that every type's colour is on it. The geometry the pictures draw is checked
against the environment independently (distances of the triangulated surfaces), and the cable
colours against :func:`rcdpr.constraints.evaluate.evaluate_poses`.
"""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr.constraints.evaluate import CONSTRAINT_BITS, evaluate_poses
from rcdpr.errors import ProblemError
from rcdpr.plots.draw import gids, layout_overlaps
from rcdpr.plots.scene import (CABLE_OK_COLOR, CONSTRAINT_COLORS, OBSTACLE_COLORS,
                               OBSTACLE_KINDS, cable_color, cable_states, scene_obstacles)

from pictureutil import CELL_PLAN, KINDS, colour_pixels, every_obstacle_cell

MIN_PIXELS = 40   # a drawn obstacle covers far more; stray anti-aliasing far fewer


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    return every_obstacle_cell(tmp_path_factory.mktemp("cell"))


@pytest.fixture(scope="module")
def cell_map(cell):
    from rcdpr.mapping.engine import compute_map

    return compute_map(cell)


@pytest.fixture(scope="module")
def cell_plan(cell, cell_map):
    from rcdpr import planning
    from rcdpr.planning.selection import select_configurations
    from rcdpr.planning.settings import PlanSettings

    settings = PlanSettings(**CELL_PLAN)
    sel = select_configurations(cell_map, settings.h1, settings.h2)
    plan = planning.plan(cell_map, cell.configurations(), settings, selection=sel)
    return plan, sel


def drawn(gid_list) -> dict:
    """{kind: set of object indices} of the ``obstacle:<kind>:<i>`` artists."""
    out: dict = {}
    for g in gid_list:
        if g.startswith("obstacle:"):
            _, kind, i = g.split(":")
            out.setdefault(kind, set()).add(int(i))
    return out


def labelled(gid_list) -> set:
    out = set()
    for g in gid_list:
        if g.startswith("obstacle-label:"):
            out.update(int(i) for i in g.split(":")[1].split(","))
    return out


def assert_every_obstacle(gid_list, cell, views: int, *, labels=True):
    """Each object drawn in ``views`` views; each labelled (when asked)."""
    n = len(cell.environment.objects)
    kinds = drawn(gid_list)
    assert set(kinds) == set(OBSTACLE_KINDS)
    assert set().union(*kinds.values()) == set(range(n))
    for i in range(n):
        assert sum(g.endswith(f":{i}") and g.startswith("obstacle:") for g in gid_list) == views
    if labels:
        assert labelled(gid_list) == set(range(n))


def assert_colours(png):
    for kind in OBSTACLE_KINDS:
        assert colour_pixels(png, OBSTACLE_COLORS[kind]) > MIN_PIXELS, kind


# ---------------------------------------------------------------------------------------------
# the scene: geometry and labels of every obstacle type, cable states
# ---------------------------------------------------------------------------------------------

def test_scene_has_every_type_with_its_name(cell):
    obs = scene_obstacles(cell.environment)
    assert {o.kind: o.label for o in obs} == KINDS
    assert [o.index for o in obs] == list(range(5))
    assert all(o.triangles.ndim == 3 and o.triangles.shape[1:] == (3, 3) for o in obs)


def test_scene_label_falls_back_to_type_and_index(tmp_path):
    import yaml

    from pictureutil import write_every_obstacle_cell
    from rcdpr.model import load_problem

    f = write_every_obstacle_cell(tmp_path)
    d = yaml.safe_load(f.read_text())
    for o in d["environment"]["objects"]:
        o.pop("name")
    f.write_text(yaml.safe_dump(d))
    obs = scene_obstacles(load_problem(f).environment)
    assert [o.label for o in obs] == [f"{o.kind} {o.index}" for o in obs]


def test_triangulated_surfaces_match_the_environment(cell):
    """Every drawn vertex lies on the object's surface (independent distance formulas)."""
    from rcdpr.constraints.collision import point_segment_distance

    env = cell.environment
    obs = {o.kind: o for o in scene_obstacles(env)}
    v = {k: o.triangles.reshape(-1, 3) for k, o in obs.items()}
    (p0,), (p1,), (r,) = env.capsules()
    assert np.allclose(point_segment_distance(v["capsule"], p0, p1), r, atol=1e-9)
    (c0,), (c1,), (r,) = env.cylinders()
    axis = (c1 - c0) / np.linalg.norm(c1 - c0)
    s = (v["cylinder"] - c0) @ axis
    radial = np.linalg.norm(v["cylinder"] - c0 - np.outer(s, axis), axis=1)
    on_side = np.isclose(radial, r, atol=1e-9)
    on_cap = np.isclose(s, 0, atol=1e-9) | np.isclose(s, np.linalg.norm(c1 - c0), atol=1e-9)
    assert np.all(on_side | on_cap) and np.all(radial <= r + 1e-9)
    assert on_side.any() and on_cap.any()
    (c,), (r,) = env.spheres()
    assert np.allclose(np.linalg.norm(v["sphere"] - c, axis=1), r, atol=1e-9)
    (bc,), (bR,), (bh,) = env.boxes()
    local = np.abs((v["box"] - bc) @ bR)            # box frame
    assert np.allclose(local, bh, atol=1e-9)        # the triangles' vertices are the 8 corners
    (mesh,) = env.meshes()
    assert np.allclose(np.sort(v["mesh"].round(9), axis=0),
                       np.sort(mesh.vertices[mesh.faces].reshape(-1, 3).round(9), axis=0))


def test_mesh_is_decimated_not_dotted(cell, monkeypatch):
    import rcdpr.plots.scene as scene

    monkeypatch.setattr(scene, "MAX_MESH_FACES", 10)
    (mesh,) = cell.environment.meshes()
    ob = [o for o in scene.scene_obstacles(cell.environment) if o.kind == "mesh"][0]
    assert 0 < len(ob.triangles) <= 10 < len(mesh.faces)
    assert ob.params["n_faces"] == len(mesh.faces)


def _pose_samples(cell):
    P = cell.discretized_path().positions
    return [(j, P[i]) for j in range(cell.configurations().n_configs) for i in (0, 20, 39)]


def test_cable_states_agree_with_evaluate(cell):
    """The union of the per-cable bits is the pose's evaluate bitmask; every constraint kind
    occurs among the samples, so every colour of the legend is exercised."""
    seen = 0
    for j, t in _pose_samples(cell):
        st = cable_states(cell, j, t)
        ev = evaluate_poses(cell, [j], t[None])
        union = int(np.bitwise_or.reduce(st.bits))
        assert union == st.pose_failed == int(ev.failed[0])
        seen |= union
        env_bit = CONSTRAINT_BITS["environment_collision"]
        hit = (st.bits & env_bit) > 0
        assert np.array_equal(hit, st.environment_distance < cell.robot.cable_diameter / 2)
        assert [cable_color(b) for b in st.bits] == st.colors
    assert seen & CONSTRAINT_BITS["environment_collision"]
    assert seen & CONSTRAINT_BITS["wrench_feasibility"]


def _solid_distance(pts, kind, **g):
    """Distance [m] of points (n, 3) to a solid (0 inside), closed-form, written here."""
    if kind == "sphere":
        return np.maximum(np.linalg.norm(pts - g["c"], axis=1) - g["r"], 0.0)
    if kind == "box":
        q = np.abs((pts - g["c"]) @ g["R"]) - g["h"]
        return np.linalg.norm(np.maximum(q, 0.0), axis=1)
    a, b, r = g["p0"], g["p1"], g["r"]
    L = np.linalg.norm(b - a)
    u = (b - a) / L
    s = (pts - a) @ u
    radial = np.linalg.norm(pts - a - np.outer(s, u), axis=1)
    if kind == "capsule":
        foot = a + np.outer(np.clip(s, 0, L), u)
        return np.maximum(np.linalg.norm(pts - foot, axis=1) - r, 0.0)
    axial = np.maximum(np.maximum(-s, s - L), 0.0)                  # cylinder
    return np.hypot(np.maximum(radial - r, 0.0), axial)


def test_cable_collision_against_sampled_distances(cell):
    """A cable coloured 'environment' comes within phi_c / 2 of an obstacle, one not coloured
    stays farther: points every 2 mm along each cable against closed-form point-solid
    distances (the STL column as the cylinder it was made from; its 32-gon differs by < 1 mm);
    cables between 0.5 mm and phi_c / 2 + 1 cm are skipped."""
    env = cell.environment
    solids = [("capsule", dict(zip(("p0", "p1", "r"), (x[0] for x in env.capsules())))),
              ("cylinder", dict(zip(("p0", "p1", "r"), (x[0] for x in env.cylinders())))),
              ("sphere", dict(zip(("c", "r"), (x[0] for x in env.spheres())))),
              ("box", dict(zip(("c", "R", "h"), (x[0] for x in env.boxes()))))]
    col = [o for o in env.objects if o.type == "mesh"][0].pose.position
    solids.append(("cylinder", {"p0": np.add(col, [0, 0, -0.4]), "p1": np.add(col, [0, 0, 0.4]),
                                "r": 0.15}))
    half = cell.robot.cable_diameter / 2
    checked = {True: 0, False: 0}
    for j, t in _pose_samples(cell)[::2]:
        st = cable_states(cell, j, t)
        for a, b, bits in zip(st.exit_points, st.platform_points, st.bits):
            pts = np.linspace(a, b, max(2, int(np.linalg.norm(b - a) / 0.002)))
            d = min(_solid_distance(pts, k, **g).min() for k, g in solids)
            if 0.0005 < d < half + 0.01:       # near the threshold: sampling cannot decide
                continue
            flagged = bool(bits & CONSTRAINT_BITS["environment_collision"])
            assert flagged == (d < half), (j, d)
            checked[flagged] += 1
    assert checked[True] and checked[False]


# ---------------------------------------------------------------------------------------------
# one test per picture: every obstacle type drawn and labelled
# ---------------------------------------------------------------------------------------------

def _colliding_config(cell):
    from rcdpr.plots.gallery import colliding_config

    t = cell.discretized_path().positions[0]
    j = colliding_config(cell, t)
    assert j is not None, "the cell has no colliding cable at the first point"
    return j, cable_states(cell, j, t)


def test_render_shows_every_obstacle_and_colours_cables(tmp_path, cell):
    from rcdpr.plots.render import render_problem

    j, st = _colliding_config(cell)
    info = render_problem(cell, tmp_path / "r.png", config=j)
    assert info["overlaps"] == []
    assert info["objects_by_kind"] == dict.fromkeys(OBSTACLE_KINDS, 1)
    assert_every_obstacle(info["gids"], cell, views=2, labels=True)
    assert {g for g in info["gids"] if g.startswith("via:")} == {"via:A", "via:B", "via:C"}
    assert sum(g.startswith("cable:") for g in info["gids"]) == 2 * cell.robot.n_cables
    assert_colours(tmp_path / "r.png")
    assert colour_pixels(tmp_path / "r.png", CONSTRAINT_COLORS["environment_collision"]) > 20
    assert [c for c in st.colors if c != CABLE_OK_COLOR]        # some cable is coloured


def test_render_cable_colours_follow_the_bits(cell):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_hex

    from rcdpr.plots.render import draw_problem

    j, st = _colliding_config(cell)
    fig, ax = plt.subplots()
    try:
        draw_problem(ax, cell, view="top", config=j, states=st)
        lines = {ln.get_gid(): ln for ln in ax.get_lines() if (ln.get_gid() or "").startswith("cable:")}
        assert [to_hex(lines[f"cable:{i}"].get_color()) for i in range(len(st.bits))] == \
            [c.lower() for c in st.colors]
    finally:
        plt.close(fig)


def test_path_picture_shows_every_obstacle(tmp_path, cell):
    from rcdpr.plots.plot_path import plot_path

    info = plot_path(cell.discretized_path(), tmp_path / "p.png", environment=cell.environment,
                     title="cell")
    g = info["gids"]
    assert info["overlaps"] == []
    assert_every_obstacle(g, cell, views=2)
    assert {x for x in g if x.startswith("via:")} == {"via:A", "via:B", "via:C"}
    assert_colours(tmp_path / "p.png")


def test_map_picture_shows_every_obstacle(tmp_path, cell, cell_map):
    import matplotlib.pyplot as plt

    from rcdpr.plots.plot_map import map_figure, plot_feasibility_map

    fig = map_figure(cell_map, problem=cell)
    try:
        assert_every_obstacle(gids(fig), cell, views=1)
        assert layout_overlaps(fig) == []
        assert {x for x in gids(fig) if x.startswith("via:")} == {"via:A", "via:B", "via:C"}
    finally:
        plt.close(fig)
    plot_feasibility_map(cell_map, tmp_path / "m.png", problem=cell)
    assert_colours(tmp_path / "m.png")


def test_plan_picture_shows_obstacles_reconfigurations_and_tradeoff(tmp_path, cell, cell_plan):
    import matplotlib.pyplot as plt

    from rcdpr.plots.plot_plan import plan_figure, plot_plan, reconfiguration_points

    plan, sel = cell_plan
    recs = reconfiguration_points(plan)
    assert len(recs) == len(plan.steps) - 1 >= 1
    assert [r["point"] for r in recs] == \
        (np.flatnonzero(np.diff(plan.assignment)) + 1).tolist()      # where the assignment changes
    fig = plan_figure(plan, sel.feasible, problem=cell)
    try:
        g = gids(fig)
        assert_every_obstacle(g, cell, views=2)
        assert layout_overlaps(fig) == []
        assert sum(x.startswith("reconfiguration:") for x in g) == 2 * len(recs)
        assert sum(x.startswith("step:") for x in g) == 2 * len(plan.steps)
        assert {x for x in g if x.startswith("via:")} == {"via:A", "via:B", "via:C"}
        texts = [t.get_text() for ax in fig.axes for t in ax.texts] + \
            [ax.get_title() for ax in fig.axes] + [ax.get_ylabel() for ax in fig.axes]
        assert any("mu2 = " in t and "(maximized)" in t for t in texts)
        (trade,) = [ax for ax in fig.axes if ax.get_title().startswith("trade-off")]
        assert "(maximized)" in trade.get_ylabel()
        xs = np.concatenate([ln.get_xdata() for ln in trade.get_lines()])
        assert set(t["budget"] for t in plan.tradeoff) <= set(xs.tolist())
    finally:
        plt.close(fig)
    plot_plan(plan, sel.feasible, tmp_path / "plan.png", problem=cell)
    assert_colours(tmp_path / "plan.png")


def test_plan_picture_refuses_another_problem(tmp_path, cell_plan):
    from rcdpr.model import load_problem
    from rcdpr.plots.plot_plan import plot_plan

    plan, sel = cell_plan
    with pytest.raises(ProblemError) as e:
        plot_plan(plan, sel.feasible, tmp_path / "x.png", problem=load_problem("tubular-inner"))
    assert e.value.field == "path" and not (tmp_path / "x.png").exists()


# ---------------------------------------------------------------------------------------------
# RViz marker contents (no ROS needed: the core describes them)
# ---------------------------------------------------------------------------------------------

def test_marker_specs_cover_every_type_with_labels(cell):
    from rcdpr.plots.markers import obstacle_markers, quat_from_z

    obs = scene_obstacles(cell.environment)
    specs = obstacle_markers(obs)
    shapes = {s.id: s for s in specs if s.ns == "structure"}
    labels = {s.id: s for s in specs if s.ns == "obstacle_labels"}
    assert set(shapes) == set(labels) == set(range(5))
    by_kind = {o.kind: shapes[o.index] for o in obs}
    assert {k: s.type for k, s in by_kind.items()} == {
        "capsule": "CYLINDER", "cylinder": "CYLINDER", "sphere": "SPHERE", "box": "CUBE",
        "mesh": "TRIANGLE_LIST"}
    cap_index = [o.index for o in obs if o.kind == "capsule"][0]
    caps = sorted((s for s in specs if s.ns == "structure_caps"), key=lambda s: s.id)
    (p0,), (p1,), (r,) = cell.environment.capsules()
    assert [s.id for s in caps] == [2 * cap_index, 2 * cap_index + 1]
    assert all(s.type == "SPHERE" and s.scale == (2 * r,) * 3 for s in caps)
    assert np.allclose([caps[0].position, caps[1].position], [p0, p1])
    capsule = by_kind["capsule"]
    assert np.allclose(capsule.position, (p0 + p1) / 2)
    assert capsule.scale == pytest.approx((2 * r, 2 * r, np.linalg.norm(p1 - p0)))
    assert {labels[o.index].text for o in obs} == set(KINDS.values())
    assert all(s.type == "TEXT_VIEW_FACING" for s in labels.values())
    mesh = by_kind["mesh"]
    assert len(mesh.points) % 3 == 0 and len(mesh.points) == 3 * len(obs[1].triangles)
    assert mesh.scale == (1.0, 1.0, 1.0)
    env = cell.environment
    (c,), (r,) = env.spheres()
    assert np.allclose(by_kind["sphere"].position, c) and by_kind["sphere"].scale == (2 * r,) * 3
    (p0,), (p1,), (r,) = env.cylinders()
    cyl = by_kind["cylinder"]
    assert np.allclose(cyl.position, (p0 + p1) / 2)
    assert cyl.scale == pytest.approx((2 * r, 2 * r, np.linalg.norm(p1 - p0)))
    from scipy.spatial.transform import Rotation
    for d in ([0, 0, 1.0], [1.0, 0, 0], [0.3, -0.4, 0.5], [0, 0, -1.0]):
        q = quat_from_z(d)
        assert np.allclose(Rotation.from_quat(q).apply([0, 0, 1.0]), np.divide(d, np.linalg.norm(d)))
    (bc,), (bR,), (bh,) = env.boxes()
    box = by_kind["box"]
    assert np.allclose(Rotation.from_quat(box.orientation).as_matrix(), bR)
    assert np.allclose(box.scale, 2 * bh)
    for s in specs:
        assert len(s.color) == 4 and all(0 <= v <= 1 for v in s.color)


def test_blocking_constraints_brute_force():
    from rcdpr.plots.plot_map import blocking_constraints

    rng = np.random.default_rng(3)
    failed = rng.integers(0, 16, size=(30, 50)).astype(np.uint8)
    failed[:, :5] = 0                                             # feasible somewhere
    failed[rng.integers(0, 30, 10), rng.integers(5, 50, 10)] = 0
    per_point = (failed == 0).sum(axis=0)
    got = blocking_constraints(failed, per_point)
    seen = []
    for name, idx in got.items():
        for i in idx:
            counts = {n: sum(bool(failed[j, i] & b) for j in range(30))
                      for n, b in CONSTRAINT_BITS.items()}
            best = max(counts.values())
            assert counts[name] == best
            assert name == [n for n in CONSTRAINT_BITS if counts[n] == best][0]   # first of ties
            seen.append(int(i))
    assert sorted(seen) == np.flatnonzero(per_point == 0).tolist()


def test_layout_overlaps_finds_a_legend_over_an_axes():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2)
    try:
        a.plot([0, 1], label="a legend label long enough to reach the next axes")
        a.legend(loc="center left", bbox_to_anchor=(0.9, 0.5))      # reaches into b
        assert layout_overlaps(fig)
        a.get_legend().remove()
        a.legend(["x"], loc="upper left")
        assert layout_overlaps(fig) == []
    finally:
        plt.close(fig)


@pytest.mark.parametrize("case", ["tubular-outer", "tubular-inner"])
def test_bundled_case_pictures_have_no_overlapping_legends(tmp_path, case):
    from rcdpr.model import load_problem
    from rcdpr.plots.plot_path import plot_path
    from rcdpr.plots.render import render_problem

    p = load_problem(case)
    assert render_problem(p, tmp_path / "r.png", config=5)["overlaps"] == []
    assert plot_path(p.discretized_path(), tmp_path / "p.png",
                     environment=p.environment)["overlaps"] == []
