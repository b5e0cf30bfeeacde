"""Pose errors of the elasto-static model at the paper's two Table 3 configurations (§4.3).

Prints, on the bundled inner case (P_in, 500 points), the mean over the path of the largest
``||delta t||_2`` over the process-wrench vertices (mu3 of eq. 22 for one configuration) for:
the model of the maps (constant k_i = 252 kN/m, full 6 x 6 K of eq. 4); the same with one
30 N force component at a time; K_tt alone (no rotation coupling); the axial term alone (no
tension-dependent term); and k_i = E A / l0 (the cable-length stiffness of the same cables).
docs/elastostatics.md section 4 quotes these numbers. Run from the repository root:

    python bench/pose_error_check.py
"""

from __future__ import annotations

import numpy as np

from casestudy import paper as published
from rcdpr.constraints import statics
from rcdpr.constraints.evaluate import evaluate_poses
from rcdpr.constraints.stiffness import ea_axial_stiffness, stiffness_matrix
from rcdpr.model import load_problem
from rcdpr.path import build_path, load_path_spec

#: Table 3 as printed (w1, w2, w3) -> mu3 [um]; the text gives the two rows the other roles.
TABLE3_MU3 = {w: costs[1] for w, costs in published.TABLE3.items()}


def _mean_max_dt(K, V):
    dp = np.linalg.solve(K[:, None], np.broadcast_to(V, (K.shape[0],) + V.shape)[..., None])[..., 0]
    return float(np.linalg.norm(dp[..., :3], axis=-1).max(axis=1).mean())


def main() -> int:
    pr = load_problem("tubular-inner")
    path = build_path(load_path_spec(pr.path), pr.task.rotation)
    cs = pr.configurations()
    V = np.asarray(pr.task.process_wrench_vertices(), float)
    anchors = np.asarray(pr.robot.anchors, float)
    k = np.broadcast_to(np.asarray(pr.robot.stiffness, float), (anchors.shape[0],))
    ea = pr.robot.young_modulus * np.pi * (pr.robot.cable_diameter / 2) ** 2
    n = path.n_points
    print(f"P_in {n} points; process vertices {V[:, :3].tolist()} N; k = {k[0]:.0f} N/m, "
          f"E A = {ea:.0f} N")
    for w, paper in TABLE3_MU3.items():
        j = int(cs.index_of(dict(zip(cs.parameter_names, w))))
        ev = evaluate_poses(pr, np.full(n, j), path.positions)
        exits = np.asarray(cs.exit_points(np.full(n, j)), float).reshape(n, -1, 3)
        geom = statics.cable_geometry(exits, path.positions,
                                      np.broadcast_to(pr.task.rotation, (n, 3, 3)), anchors)
        tau = ev.tensions
        K = stiffness_matrix(geom, tau, k)
        rows = {"model of the maps (k const, full K)": float(np.mean(ev.position_error)),
                "same, recomputed": _mean_max_dt(K, V),
                "f_x = 30 N only": _mean_max_dt(K, V * [1, 0, 0, 0, 0, 0]),
                "f_y = 30 N only": _mean_max_dt(K, V * [0, 1, 0, 0, 0, 0]),
                "K_tt only (no rotation coupling)": float(np.mean(np.linalg.norm(np.linalg.solve(
                    K[:, None, :3, :3], np.broadcast_to(V[:, :3], (n, len(V), 3))[..., None])[..., 0],
                    axis=-1).max(axis=1))),
                "axial term only": _mean_max_dt(stiffness_matrix(geom, np.zeros_like(tau), k), V),
                "k = E A / l0": _mean_max_dt(stiffness_matrix(
                    geom, tau, ea_axial_stiffness(geom.length, tau, ea)), V)}
        print(f"\n(w1, w2, w3) = {w}: Table 3 prints mu3 = {paper:g} um; feasible at "
              f"{int(ev.feasible.sum())}/{n} points; mean cable length {geom.length.mean():.2f} m")
        for name, v in rows.items():
            print(f"  {name:40s} {v * 1e6:7.1f} um  (x {v * 1e6 / paper:.2f} of the printed row)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
