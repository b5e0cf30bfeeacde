"""Parametrized reconstruction of the paper's tubular structure and its two task paths (§4).

The paper (Gagliardini et al. 2016, §4, §4.1.3) says only: the structure is 5 m long, 2 m wide at
its extremities and 1.5 m wide at its centre, lies on the ground, has tubes of diameter 10 cm;
the platform CoM follows the tubes at d_t = 0.8 m from their axes; P_out is an Eulerian path of
450 points through 23 via-point visits (P1, P5, P11, P23 coincident), P_in an Eulerian cycle of
500 points; the pose-error thresholds of eqs. 8-9 are not given. Everything else is an unknown
of the reconstruction. :class:`Reconstruction` exposes those unknowns as parameters;
:func:`problem_yaml` / :func:`path_yaml` write the bundled case files for one parameter vector,
:func:`problem_data` gives the same problem as a mapping (for in-memory candidates of
``bench/calibrate_reconstruction.py``). ``PREVIOUS`` is the reconstruction bundled before the
calibration (issue 12); ``CHOSEN`` the calibrated one that the bundled files are generated from.

Geometry (every member):

* long axis along y_b, centred at the origin; three frames of tube axes at y = -2.5, 0, +2.5
  (suffixes ``_m``, ``_0``, ``_p``), end frames 2.0 m wide, centre frame 1.5 m wide (axes);
  frame heights ``end_height`` / ``centre_height`` (tube-axis span) are parameters;
* it lies on the ground: the bottom chords' axes are at z = r_t = 0.05 m;
* nodes ``BL, BR, TL, TR`` (bottom/top, left x < 0 / right x > 0) per frame; four longitudinal
  chords (two straight tubes each, end -> centre -> end); per frame a top tube and two posts,
  and a floor tube if ``floor_tubes``; the centre frame's transverse tubes only if
  ``centre_frame`` (otherwise the chords are still kinked at y = 0 by the 1.5 m width);
* via point of a node = node + pinv(N) (d 1): N stacks the unit normals of the faces used that
  contain the node (docs/path.md). Outer: faces top, left, right (outward), d = d_t = 0.8 m, the
  normals at the bottom nodes turned up by ``outer_lift_deg`` towards +z (the bottom face lies on
  the ground). Inner: faces top, left, right and bottom (inward), d = ``inner_offset``; with
  ``inner_end_inset`` the end via points are moved to |y| = 2.5 - inset (the inclined faces
  otherwise put them 0.04-0.12 m outside the structure).

Units SI (m, rad). Coordinates written to 0.1 mm.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import yaml

__all__ = [
    "CENTRE_WIDTH",
    "CHOSEN",
    "DOMAIN",
    "D_T",
    "END_WIDTH",
    "LENGTH",
    "N_INNER",
    "N_OUTER",
    "PLATFORM_HALF_DIAGONAL",
    "PREVIOUS",
    "ROUND5",
    "ROUND6",
    "R_TUBE",
    "Reconstruction",
    "OUTER_BARS",
    "TEXT_ROUTE_START",
    "TUBES_OFFSET_TOL",
    "OUTER_GRIDS",
    "bar_values",
    "bundled_texts",
    "check_text_constraints",
    "covered_tubes",
    "domain_violations",
    "environment_objects",
    "path_spec",
    "path_yaml",
    "problem_data",
    "offset_deviation",
    "outer_text_violations",
    "problem_yaml",
    "structure",
    "text_route_violations",
    "via_points",
]

#: Facts of the paper's text (§4, §4.1.3) [m]; fixed in every member.
LENGTH = 5.0
END_WIDTH = 2.0
CENTRE_WIDTH = 1.5
R_TUBE = 0.05          # tube diameter 10 cm
D_T = 0.8              # outer offset of the CoM from the tube axes
N_OUTER = 450
N_INNER = 500
#: Half-diagonal of the platform's anchor box (eqs. 25-32: |x| <= 0.135, |y| <= 0.135,
#: |z| <= 0.125): a CoM farther than r_t + this from every tube axis keeps the platform's
#: anchor box clear of the tubes.
PLATFORM_HALF_DIAGONAL = math.sqrt(0.135 ** 2 + 0.100 ** 2 + 0.125 ** 2)
PLATFORM_HALF_HEIGHT = 0.125
_FRAMES = (("m", -LENGTH / 2), ("0", 0.0), ("p", LENGTH / 2))
_CORNERS = ("BL", "BR", "TL", "TR")


@dataclass(frozen=True)
class Reconstruction:
    """One member of the family (every field is an unknown of the paper's text).

    Attributes
    ----------
    end_height, centre_height : float
        Height of the end / centre frames, tube-axis span [m] (the paper gives widths only).
    centre_frame : bool
        The centre frame's transverse tubes (top, posts, floor) exist.
    floor_tubes : bool
        The frames have a transverse tube on the floor (closed rectangles) instead of being
        portals.
    outer_end_frames : bool
        P_out also follows the end frames' top tubes and posts (not only chords and centre frame).
    outer_floor_chords : bool
        P_out also follows the two bottom chords (on the floor); otherwise the lateral faces
        are followed along the top chords and the posts only.
    outer_offset_mode, inner_offset_mode : {"planes", "axis", "tubes"}
        How the offset d of P_out / P_in is taken at a node: ``planes`` -- d from every face plane used that
        contains the node (pinv construction; at a corner the via point is d sqrt(2) from the
        corner tube's axis); ``axis`` -- d from the node along the same direction, i.e. d from
        the corner tube's axis; ``tubes`` (P_out only) -- d from the axis line of *every* tube
        direction meeting at the node (its chords, the transverse x_b and the vertical z_b
        direction), so that every leg runs d from the axis of the tube it follows, as the
        paper's "offset d_t with respect to the central axes of the tubes" reads for a path
        that follows all of them (:func:`_tubes_offset`).
    outer_lift_deg : float
        Offset direction at the floor-level nodes of P_out: the lateral normals turned up by
        this angle [deg] (0: horizontal, the CoM 5 cm above the floor). Not used by ``tubes``
        (the offset from the vertical posts fixes the height).
    outer_closed : bool
        P_out closed (P1 = P23, the paper's coincident end points) or open.
    outer_route, inner_route : int
        Index of the optimal postman route (``rcdpr.path``, deterministic order).
    outer_text_route : bool
        P_out starts at :data:`TEXT_ROUTE_START`; with the whole frame followed, closed, and
        ``outer_route`` the first route with P1 = P5 = P11 = P23 it is the Fig. 15 reading:
        23 via-point visits, the 1st, 5th, 11th and 23rd at one via point
        (:func:`text_route_violations`).
    inner_offset : float
        Offset of P_in from the tube axes [m] (d_t = 0.8 m does not fit inside 1.5 m).
    inner_end_inset : float or None
        None: P_in's end via points where the construction puts them (0.04-0.12 m beyond the
        end planes, the faces being inclined); a number: moved to |y| = 2.5 m - inset, i.e. this
        far inside the end frames [m].
    position_error_max : float
        delta t_c of eq. 8, every axis [m].
    orientation_error_max : float
        delta phi_c of eq. 9, every axis [rad].
    """

    end_height: float = 2.0
    centre_height: float = 1.5
    centre_frame: bool = True
    floor_tubes: bool = True
    outer_end_frames: bool = True
    outer_floor_chords: bool = True
    outer_offset_mode: str = "planes"
    outer_lift_deg: float = 30.0
    outer_closed: bool = False
    outer_route: int = 0
    outer_text_route: bool = False
    inner_offset_mode: str = "planes"
    inner_offset: float = 0.4
    inner_end_inset: float | None = None
    inner_route: int = 0
    position_error_max: float = 0.001
    orientation_error_max: float = 0.01

    def replace(self, **kw) -> Reconstruction:
        return dataclasses.replace(self, **kw)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    def label(self) -> str:
        """Compact one-line form (for tables)."""
        d = self.as_dict()
        return ", ".join(f"{k}={_fmt(v)}" for k, v in d.items())


def _fmt(v):
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


#: The reconstruction bundled before issue 12 (square frames, height = width).
PREVIOUS = Reconstruction()
#: The member chosen by calibration rounds 1-5 (covers counted per class of identical maps,
#: P_out along the chords and the centre frame only, 18 visits).
ROUND5 = Reconstruction(end_height=1.5, centre_height=1.5, centre_frame=True, floor_tubes=True,
                        outer_end_frames=False, outer_offset_mode="axis", outer_lift_deg=30.0,
                        outer_closed=False, inner_offset_mode="planes", inner_offset=0.55,
                        position_error_max=0.0015)
#: The best fitted score of bench/calibrate_reconstruction.py rounds 6-7 (docs/reconstruction.md),
#: with P_out along the Fig. 15 route at d_t from every tube axis; the bundled files are
#: generated from it.
ROUND6 = Reconstruction(end_height=1.25, centre_height=1.25, centre_frame=True, floor_tubes=True,
                        outer_end_frames=True, outer_floor_chords=True, outer_offset_mode="tubes",
                        outer_closed=True, outer_route=3638, outer_text_route=True,
                        inner_offset_mode="planes", inner_offset=0.55, position_error_max=0.0015)
#: The reconstruction the bundled case files are generated from.
CHOSEN = ROUND6


# ----------------------------------------------------------------- fixed text of the cases
_ROBOT = """\
robot:
  # Step I (§3.1, §4.1.1). m = 8 cables.
  # Platform anchor points b_i^p, eqs. 25-32, platform frame F_p [m], with
  # w_p = l_p = 0.20 m, h_p = 0.25 m and the offset c0 = 0.035 m:
  #   b1 = [-w_p/2 - c0, -l_p/2,      -h_p/2]    b2 = [-w_p/2,      -l_p/2 - c0,  h_p/2]
  #   b3 = [-w_p/2 - c0,  l_p/2,      -h_p/2]    b4 = [-w_p/2,       l_p/2 + c0,  h_p/2]
  #   b5 = [ w_p/2 + c0,  l_p/2,      -h_p/2]    b6 = [ w_p/2,       l_p/2 + c0,  h_p/2]
  #   b7 = [ w_p/2 + c0, -l_p/2,      -h_p/2]    b8 = [ w_p/2,      -l_p/2 - c0,  h_p/2]
  # (the paper prints eq. 30 as "p_6"; it is b_6.)
  anchors:
    - [-0.135, -0.100, -0.125]   # b1
    - [-0.100, -0.135,  0.125]   # b2
    - [-0.135,  0.100, -0.125]   # b3
    - [-0.100,  0.135,  0.125]   # b4
    - [ 0.135,  0.100, -0.125]   # b5
    - [ 0.100,  0.135,  0.125]   # b6
    - [ 0.135, -0.100, -0.125]   # b7
    - [ 0.100, -0.135,  0.125]   # b8
  cable_diameter: 0.004          # phi_c = 4 mm
  young_modulus: 100.0e+9        # E = 100 GPa (informative: the stiffness model is constant)
  stiffness_model: constant
  stiffness: 252.0e+3            # k_i = 252 kN/m for every cable (§4.1.1)
  tension_min: 0.0               # eq. 5
  # tau_max = min(tau_max1, tau_max2) = min(34.95 kN / 5, 2 * 10 * 45 N m / 0.15 m)
  #         = min(6990 N, 6000 N) = 6000 N  (§4.1.1)
  structural_tension_max: 34950.0   # structural maximum cable tension [N]
  tension_safety_factor: 5.0        # k_s1  -> tau_max1 = 6990 N
  motor:
    torque: 45.0                 # tau_M [N m]
    nominal_speed_rpm: 3000.0    # omega_M (not used by the model)
    gearbox_ratio: 10.0          # rho_R
    winch_diameter: 0.15         # phi_W [m]  -> tau_max2 = 6000 N

"""

#: The base of both layouts (the same robot frame, §4.1.1).
_BASE = """\
layout:
  # Base of the robot (§4.1.1): l_s = 7 m (along y_b), w_s = 4.5 m (along x_b), h_s = 4 m.
  constants: {ls: 7.0, ws: 4.5, hs: 4.0}
  base:
    min: [-ws/2, -ls/2, 0.0]
    max: [ ws/2,  ls/2, hs]
"""

_LAYOUT = {
    "outer": _BASE + """\
  # Design parameters and value sets, eqs. 37-40 (declared order v1, v2, v3, v4 = index order,
  # v4 varies fastest). v1, v3: x of the two vertical planes of exit points; v2, v4: heights.
  # Pulleys move on sliding bars in steps of @STEP@ m (@STEP_SOURCE@).
  parameters:
    v1:
      description: x of exit points A1-A4 (eq. 37)
      values: @X_VALUES@
    v2:
      description: z of exit points A2, A4, A6, A8 (eq. 38)
      values: @Z_VALUES@
    v3:
      description: x of exit points A5-A8 (eq. 39)
      values: @X_VALUES@
    v4:
      description: z of exit points A1, A3, A5, A7 (eq. 40)
      values: @Z_VALUES@
  # Exit points a_i^b, eqs. 33-36 (@COUNTS@ configurations).
  # Note: configurations with v2 == v4 have coincident exit points A1 = A2, A3 = A4, ...; they
  # are kept (as in the paper); the constraints of §3.5 reject them where they matter.
  exit_points:
    - [v1, -ls/2, v4]   # a1
    - [v1, -ls/2, v2]   # a2
    - [v1,  ls/2, v4]   # a3
    - [v1,  ls/2, v2]   # a4
    - [v3,  ls/2, v4]   # a5
    - [v3,  ls/2, v2]   # a6
    - [v3, -ls/2, v4]   # a7
    - [v3, -ls/2, v2]   # a8
""",
    "inner": _BASE + """\
  # Design parameters and value sets, eqs. 45-47 (declared order w1, w2, w3 = index order,
  # w3 varies fastest). w1: half distance in x of the two planes of exit points; w2, w3: heights.
  parameters:
    w1:
      description: half distance along x_b of the exit-point planes (eq. 45)
      values: [0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25]
    w2:
      description: z of exit points A1, A3, A5, A7 (eq. 46)
      values: [0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25]
    w3:
      description: z of exit points A2, A4, A6, A8 (eq. 47)
      values: [0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25]
  # Exit points a_i^b, eqs. 41-44 (10 x 9 x 9 = 810 configurations). With w1 = 0 all exit points
  # lie in the plane x = 0; kept as in the paper (the wrench constraint rejects them).
  exit_points:
    - [-w1, -ls/2, w2]   # a1
    - [-w1, -ls/2, w3]   # a2
    - [-w1,  ls/2, w2]   # a3
    - [-w1,  ls/2, w3]   # a4
    - [ w1,  ls/2, w2]   # a5
    - [ w1,  ls/2, w3]   # a6
    - [ w1, -ls/2, w2]   # a7
    - [ w1, -ls/2, w3]   # a8
""",
}


#: The outer layout's sliding bars (§4.1.1): per parameter, the (first, last) pulley position
#: of each bar segment [m] -- the end values of eqs. 37-40. The paper's pulleys stop every
#: 0.25 m; a finer grid (issue 16) keeps the segments and fills them at ``step``.
OUTER_BARS = {"x": ((-2.10, -1.10), (1.10, 2.10)), "z": ((0.10, 1.10), (1.90, 3.40))}
#: Bundled outer variants: case suffix -> bar step [m]. ``tubular-outer`` is the paper's grid;
#: ``tubular-outer-10cm`` (ASSUMPTION, not in the paper: the same bars with pulleys every
#: 0.10 m, 22 x 27 x 22 x 27 = 352,836 configurations) is the scaling case of issue 16.
#: The 10 cm grid does not contain the 25 cm one (-1.85 m, say, is not a multiple of 0.10 m
#: from -2.10 m): only the segment ends and a few heights are shared.
OUTER_GRIDS = {"outer": 0.25, "outer-10cm": 0.10}


def bar_values(axis: str, step: float) -> list:
    """Pulley positions of the outer bars of ``axis`` (``"x"``: v1, v3; ``"z"``: v2, v4) at
    ``step`` [m], rounded to 1 mm.

    Raises
    ------
    ValueError
        ``step`` is not positive or does not divide every bar segment.
    """
    if not step > 0:
        raise ValueError(f"grid step must be > 0, got {step!r}")
    out = []
    for lo, hi in OUTER_BARS[axis]:
        n = (hi - lo) / step
        if abs(n - round(n)) > 1e-9:
            raise ValueError(f"grid step {step} m does not divide the bar {lo:.2f}..{hi:.2f} m")
        out += [round(lo + k * step, 3) for k in range(int(round(n)) + 1)]
    return out


def _outer_layout(step: float) -> str:
    x, z = bar_values("x", step), bar_values("z", step)
    counts = f"{len(x)} x {len(z)} x {len(x)} x {len(z)} = {len(x) ** 2 * len(z) ** 2:,}"
    return (_LAYOUT["outer"].replace("@X_VALUES@", "[" + ", ".join(f"{v:.2f}" for v in x) + "]")
            .replace("@Z_VALUES@", "[" + ", ".join(f"{v:.2f}" for v in z) + "]")
            .replace("@STEP@", f"{step:.2f}")
            .replace("@STEP_SOURCE@", "§4.1.1" if step == 0.25 else
                     "ASSUMPTION, issue 16: the paper's 0.25 m refined")
            .replace("@COUNTS@", counts))


def _layout(case: str) -> str:
    """Layout text of ``case`` (``outer``, ``outer-10cm``, ``inner``)."""
    return _outer_layout(OUTER_GRIDS[case]) if case in OUTER_GRIDS else _LAYOUT[case]


def _path_case(case: str) -> str:
    """The path of ``case``: every outer grid follows P_out."""
    return "outer" if case in OUTER_GRIDS else case


# ----------------------------------------------------------------------------- structure
def _frame_dims(rec: Reconstruction):
    """(suffix, y, half width, height) of the three frames [m]."""
    hw = {"m": END_WIDTH / 2, "0": CENTRE_WIDTH / 2, "p": END_WIDTH / 2}
    h = {"m": rec.end_height, "0": rec.centre_height, "p": rec.end_height}
    return [(f, y, hw[f], h[f]) for f, y in _FRAMES]


def structure(rec: Reconstruction):
    """Nodes, tubes and faces of the structure of ``rec``.

    Returns
    -------
    nodes : dict name -> ndarray (3,)
        Frame corners (tube axes) [m], e.g. ``TR_0``.
    tubes : list of (name, a, b)
        Every tube (capsule of radius R_TUBE) as its end nodes, in the order of the YAML.
    faces : dict name -> list of 4 node names
        The planar trapezoids ``top|left|right|bottom`` of each half (``m0``, ``0p``).
    """
    nodes = {}
    for f, y, hw, h in _frame_dims(rec):
        nodes[f"BL_{f}"] = np.array([-hw, y, R_TUBE])
        nodes[f"BR_{f}"] = np.array([hw, y, R_TUBE])
        nodes[f"TL_{f}"] = np.array([-hw, y, R_TUBE + h])
        nodes[f"TR_{f}"] = np.array([hw, y, R_TUBE + h])
    tubes = []
    names = {"m": "s", "0": "c", "p": "n"}
    for f, _, _, _ in _frame_dims(rec):
        if f == "0" and not rec.centre_frame:
            continue
        if rec.floor_tubes:
            tubes.append((f"frame-{names[f]}-bottom", f"BL_{f}", f"BR_{f}"))
        tubes.append((f"frame-{names[f]}-top", f"TL_{f}", f"TR_{f}"))
        tubes.append((f"frame-{names[f]}-left", f"BL_{f}", f"TL_{f}"))
        tubes.append((f"frame-{names[f]}-right", f"BR_{f}", f"TR_{f}"))
    for c in _CORNERS:
        tubes.append((f"chord-{c.lower()}-south", f"{c}_m", f"{c}_0"))
        tubes.append((f"chord-{c.lower()}-north", f"{c}_0", f"{c}_p"))
    faces = {}
    for a, b in (("m", "0"), ("0", "p")):
        faces[f"top_{a}{b}"] = [f"TL_{a}", f"TR_{a}", f"TR_{b}", f"TL_{b}"]
        faces[f"right_{a}{b}"] = [f"BR_{a}", f"TR_{a}", f"TR_{b}", f"BR_{b}"]
        faces[f"left_{a}{b}"] = [f"BL_{a}", f"TL_{a}", f"TL_{b}", f"BL_{b}"]
        faces[f"bottom_{a}{b}"] = [f"BL_{a}", f"BR_{a}", f"BR_{b}", f"BL_{b}"]
    return nodes, tubes, faces


def _normals(nodes, faces):
    centre = np.mean(list(nodes.values()), axis=0)
    out = {}
    for k, c in faces.items():
        P = [nodes[x] for x in c]
        n = np.cross(P[1] - P[0], P[3] - P[0])
        n /= np.linalg.norm(n)
        out[k] = n if np.dot(np.mean(P, axis=0) - centre, n) > 0 else -n
    return out


def via_points(rec: Reconstruction, case: str) -> dict:
    """Via points of P_out (``case="outer"``) or P_in (``"inner"``) [m], unrounded.

    Via point = node + pinv(N) (d 1), N the unit normals (outward for the outer path, inward
    for the inner one) of the faces used that contain the node; see the module docstring.
    """
    nodes, _, faces = structure(rec)
    normal = _normals(nodes, faces)
    if case == "outer":
        sign, d, used, lift = 1.0, D_T, ("top", "left", "right"), math.radians(rec.outer_lift_deg)
        mode = rec.outer_offset_mode
    elif case == "inner":
        sign, d, used, lift = -1.0, rec.inner_offset, ("top", "left", "right", "bottom"), 0.0
        mode = rec.inner_offset_mode
    else:
        raise ValueError(f"case must be 'outer' or 'inner', got {case!r}")
    out = {}
    if mode == "tubes":
        if case != "outer":
            raise ValueError("offset mode 'tubes' is defined for P_out only")
        _, tubes, _ = structure(rec)
        return {name: p + _tubes_offset(rec, name, p, nodes, tubes, d) for name, p in nodes.items()}
    for name, p in nodes.items():
        N = np.array([sign * normal[f] for f in faces if name in faces[f] and f.startswith(used)])
        if lift and name.startswith("B"):
            N = math.cos(lift) * N + math.sin(lift) * np.array([0.0, 0.0, 1.0])
        delta = np.linalg.pinv(N) @ np.full(len(N), d)
        if mode == "axis":
            delta *= d / np.linalg.norm(delta)
        elif mode != "planes":
            raise ValueError(f"offset mode must be 'planes' or 'axis', got {mode!r}")
        v = p + delta
        if case == "inner" and rec.inner_end_inset is not None and not name.endswith("_0"):
            v[1] = math.copysign(LENGTH / 2 - rec.inner_end_inset, v[1])
        out[name] = v
    return out


#: Largest deviation [m] of a ``tubes`` offset from d_t: at the centre nodes the two chord halves
#: meet at an angle (2 m / 1.5 m widths), so one point cannot be exactly d_t from both of them
#: and from the transverse and vertical tubes (least squares: within 4.1 cm).
TUBES_OFFSET_TOL = 0.05


def _tubes_offset(rec: Reconstruction, name: str, p, nodes, tubes, d: float) -> np.ndarray:
    """Offset of the ``tubes`` mode at node ``name`` [m]: the point d from the axis line of each
    tube direction meeting there (the chords through the node, x_b, z_b), by Gauss-Newton least
    squares on ``|P_t delta| - d`` (``P_t`` the projector orthogonal to direction ``t``), from
    d / sqrt(2) (sx, sy, 1): outward in x, upward (the floor), outward in y at the end frames and
    towards +y at the centre frame (the side is a mirror image; +y is the convention).

    For three orthogonal directions the solution is exactly d / sqrt(2) (sx, sy, 1): d from all
    three axes, d sqrt(3/2) from the node.
    """
    dirs = [np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])]
    for t, a, b in tubes:
        if t.startswith("chord-") and name in (a, b):
            v = nodes[b] - nodes[a]
            dirs.append(v / np.linalg.norm(v))
    sy = math.copysign(1.0, p[1]) if abs(p[1]) > 1e-9 else 1.0
    x = d / math.sqrt(2.0) * np.array([math.copysign(1.0, p[0]), sy, 1.0])
    for _ in range(50):
        q = np.array([x - (x @ t) * t for t in dirs])
        n = np.linalg.norm(q, axis=1)
        step = np.linalg.lstsq(q / n[:, None], d - n, rcond=None)[0]
        x = x + step
        if np.abs(step).max() < 1e-12:
            break
    return x


def covered_tubes(rec: Reconstruction, case: str) -> list:
    """Tubes (name, a, b) the path of ``case`` follows: the chords, and the frames' top tubes and
    posts (end frames on P_out only with ``outer_end_frames``); floor tubes never.
    """
    _, tubes, _ = structure(rec)
    out = []
    for t in tubes:
        name = t[0]
        if name.endswith("-bottom"):
            continue
        if (case == "outer" and not rec.outer_end_frames and name.startswith("frame-")
                and not name.startswith("frame-c-")):
            continue
        if case == "outer" and not rec.outer_floor_chords and name.startswith(("chord-bl",
                                                                               "chord-br")):
            continue
        out.append(t)
    # chords first, then per frame top tube and posts (the order of the route's tie-breaks)
    return sorted(out, key=lambda t: not t[0].startswith("chord-"))


#: The Fig. 15 reading of P_out (§4.1.3: "23 points in sequence, from P1 to P23 ... P1, P5, P11
#: and P23 are coincident"). ASSUMPTION, how it was found: the whole frame followed (chords, the
#: three frames' top tubes and posts; 17 tubes) and closed has optimal postman routes of 22
#: legs, i.e. 23 visits; a via point visited four times (start, end and twice between) needs
#: degree 6 after the postman's repeats, which TL_0 has when its post and north chord are the
#: repeated ones. The route is the first optimal route from TL_0 (``rcdpr.path`` order) whose
#: 1st, 5th, 11th and 23rd visits are TL_0 (``outer_route``, found by
#: ``bench/calibrate_reconstruction.py``); the text fixes nothing more of the order.
TEXT_ROUTE_START = "TL_0"
#: Via-point visits of P_out and the coincident ones (1-based P_i), §4.1.3.
TEXT_ROUTE_VISITS = 23
TEXT_ROUTE_COINCIDENT = (1, 5, 11, 23)


def text_route_violations(route: list) -> list:
    """Why the via-point sequence ``route`` (names, in visiting order) is not the Fig. 15 route:
    empty when it has 23 visits and the 1st, 5th, 11th and 23rd are one via point.
    """
    bad = []
    if len(route) != TEXT_ROUTE_VISITS:
        bad.append(f"P_out route has {len(route)} via-point visits, the text {TEXT_ROUTE_VISITS}")
    elif len({route[i - 1] for i in TEXT_ROUTE_COINCIDENT}) != 1:
        bad.append("P_out route: P1, P5, P11, P23 are not one via point ("
                   + ", ".join(route[i - 1] for i in TEXT_ROUTE_COINCIDENT) + ")")
    return bad


def offset_deviation(rec: Reconstruction, path) -> np.ndarray:
    """Per P_out point, distance to the axis line of the tube its leg follows minus d_t [m]
    (``path``: the built :class:`rcdpr.path.Path` of P_out; legs over via pairs that are not a
    tube -- none in this family -- give NaN).
    """
    nodes, tubes, _ = structure(rec)
    axis = {frozenset((a, b)): (nodes[a], nodes[b]) for _, a, b in tubes}
    out = np.full(path.n_points, np.nan)
    for k, (a, b) in enumerate(path.segments):
        ends = axis.get(frozenset((a, b)))
        sel = path.segment == k
        if ends is None or not sel.any():
            continue
        p0, p1 = ends
        t = (p1 - p0) / np.linalg.norm(p1 - p0)
        q = path.positions[sel] - p0
        out[sel] = np.linalg.norm(q - (q @ t)[:, None] * t, axis=1) - D_T
    return out


def outer_text_violations(rec: Reconstruction, path) -> list:
    """Violations of §4.1.3 by the built P_out ``path`` of ``rec`` (empty = consistent): with
    ``outer_text_route`` the Fig. 15 route (:func:`text_route_violations`); with the ``tubes``
    offset every point within :data:`TUBES_OFFSET_TOL` of d_t from the axis of the tube it
    follows (:func:`offset_deviation`).
    """
    bad = text_route_violations(path.route) if rec.outer_text_route else []
    if rec.outer_offset_mode == "tubes":
        dev = offset_deviation(rec, path)
        worst = float(np.nanmax(np.abs(dev))) if np.isfinite(dev).any() else float("inf")
        if np.isnan(dev).any() or worst > TUBES_OFFSET_TOL:
            bad.append(f"P_out offset: a point {worst:.3f} m off d_t = {D_T} m from its tube's axis")
    return bad


def path_spec(rec: Reconstruction, case: str) -> dict:
    """The ``path:`` mapping of P_out / P_in (format of :class:`rcdpr.path.PathSpec`)."""
    vias = via_points(rec, case)
    segs = covered_tubes(rec, case)
    used = {v for _, a, b in segs for v in (a, b)}
    spec = {"via_points": {k: [round(float(x), 4) + 0.0 for x in v]
                           for k, v in vias.items() if k in used},
            "segments": [[a, b] for _, a, b in segs]}
    if case == "outer":
        if rec.outer_text_route:
            spec["start"] = TEXT_ROUTE_START
        spec.update(closed=rec.outer_closed, supplementary="repeat", n_points=N_OUTER,
                    route=rec.outer_route)
    else:
        spec.update(start="BL_m", closed=True, supplementary="repeat", n_points=N_INNER,
                    route=rec.inner_route)
    return spec


def environment_objects(rec: Reconstruction) -> list:
    nodes, tubes, _ = structure(rec)
    return [{"type": "capsule", "name": n, "p0": [round(float(x), 6) + 0.0 for x in nodes[a]],
             "p1": [round(float(x), 6) + 0.0 for x in nodes[b]], "radius": R_TUBE}
            for n, a, b in tubes]


def _task(rec: Reconstruction) -> dict:
    return {"mass": 31.0, "gravity": [0.0, 0.0, -10.0],
            "process_wrench_min": [-30.0, -30.0, 0.0, 0.0, 0.0, 0.0],
            "process_wrench_max": [30.0, 30.0, 0.0, 0.0, 0.0, 0.0],
            "orientation": {"rpy": [0.0, 0.0, 0.0]},
            "position_error_max": [rec.position_error_max] * 3,
            "orientation_error_max": [rec.orientation_error_max] * 3}


def problem_data(rec: Reconstruction, case: str, grid_step: float | None = None) -> dict:
    """The whole problem of ``tubular-<case>`` as a mapping, path inline (for
    :func:`rcdpr.model.parse_problem`; equal in content to :func:`problem_yaml`). ``case``:
    ``outer``, ``inner`` or an outer grid of :data:`OUTER_GRIDS` (``outer-10cm``);
    ``grid_step``: the outer bars at this step [m] instead (:func:`bar_values`).
    """
    layout = _layout(case) if grid_step is None else _outer_layout(grid_step)
    fixed = yaml.safe_load(_ROBOT + layout)
    name = f"tubular-{case}" if grid_step is None else f"tubular-outer-{grid_step:g}m"
    return {"name": name, "robot": fixed["robot"], "layout": fixed["layout"],
            "task": _task(rec), "environment": {"objects": environment_objects(rec)},
            "path": path_spec(rec, _path_case(case))}


# ---------------------------------------------------------------------------------- files
def _flow(x) -> str:
    text = yaml.safe_dump(x, default_flow_style=True, sort_keys=False, width=1000).strip()
    return text[:-4].strip() if text.endswith("\n...") else text   # a scalar ends the document


def _header(rec: Reconstruction, what: str) -> str:
    lines = [("# GENERATED by bench/casestudy/tubular.py (bench/calibrate_reconstruction.py "
              "--write) -- do not edit by hand."),
             f"# {what}",
             "# Reconstruction parameters (not in the paper; chosen by calibration, see",
             "# docs/reconstruction.md and src/rcdpr/cases/README.md):"]
    for k, v in rec.as_dict().items():
        lines.append(f"#   {k} = {_fmt(v)}")
    return "\n".join(lines) + "\n"


def path_yaml(rec: Reconstruction, case: str) -> str:
    """Text of ``tubular-<case>.path.yaml``."""
    spec = path_spec(rec, case)
    what = ("Outer task path P_out (paper §4.1.3, Figs. 14-15): the CoM at d_t = 0.8 m from the "
            "tube axes." if case == "outer" else
            "Inner task path P_in (paper §4.1.3): Eulerian cycle inside the structure.")
    how = ("# Via point = node + the offset d_t = 0.8 m from the axis of every tube direction at "
           "the node (casestudy.tubular.via_points, mode 'tubes');"
           if case == "outer" and rec.outer_offset_mode == "tubes" else
           "# Via point = node + pinv(N) (d 1), N = unit normals of the faces used at the node "
           "(casestudy.tubular.via_points);")
    if case == "outer" and rec.outer_text_route:
        how += ("\n# route: closed, from TL_0, the first optimal route with P1 = P5 = P11 = P23 "
                "(23 visits, Fig. 15 reading).")
    out = [_header(rec, what), how,
           ("# segments = the tubes followed (casestudy.tubular.covered_tubes). Coordinates [m], "
           "0.1 mm."), "", "via_points:"]
    out += [f"  {k}: {_flow(v)}" for k, v in spec["via_points"].items()]
    out.append("segments:")
    out += [f"  - {_flow(s)}" for s in spec["segments"]]
    for k in ("start", "closed", "supplementary", "n_points", "route"):
        if k in spec:
            out.append(f"{k}: {_flow(spec[k]) if not isinstance(spec[k], str) else spec[k]}")
    return "\n".join(out) + "\n"


def problem_yaml(rec: Reconstruction, case: str) -> str:
    """Text of ``tubular-<case>.yaml`` (the path in ``tubular-<case>.path.yaml``)."""
    n_outer = len(bar_values("x", OUTER_GRIDS.get(case, 0.25))) ** 2 \
        * len(bar_values("z", OUTER_GRIDS.get(case, 0.25))) ** 2
    grid = "" if OUTER_GRIDS.get(case, 0.25) == 0.25 else \
        f" with pulleys every {OUTER_GRIDS[case]:.2f} m"
    title = {"outer": f"OUTER faces (§4.1.2, Fig. 12, eqs. 33-40): 4 design parameters v1..v4"
                      f"{grid}, {n_outer:,} configurations.",
             "inner": "INNER faces (§4.1.2, Fig. 13, eqs. 41-47): 3 design parameters w1..w3, "
                      "810 configurations."}[_path_case(case)]
    desc = {"outer": "8-cable RCDPR painting/sandblasting the outer faces of a 5 m tubular "
                     "structure; parallelepiped exit-point layout with parameters v1..v4 "
                     "(eqs. 33-40).",
            "inner": "8-cable RCDPR painting/sandblasting the inner faces of a 5 m tubular "
                     "structure; exit points symmetric about the plane y_b O z_b, parameters "
                     "w1..w3 (eqs. 41-47)."}[_path_case(case)]
    task = _task(rec)
    out = [_header(rec, f"Case study of Gagliardini et al. 2016, §4: RCDPR layout for the {title}"),
           ("# Units: SI (m, N, kg, Pa, N/m, rad). Frames: base frame F_b with z up, origin on the "
           "floor at the"),
           ("# centre of the 7 m (y) x 4.5 m (x) base. Everything not stated in the paper is marked "
           "ASSUMPTION."),
           f"name: tubular-{case}", "description: >-", f"  Gagliardini et al. 2016, section 4: {desc}",
           "", _ROBOT.rstrip("\n"), "", _layout(case).rstrip("\n"), "",
           "task:",
           "  # §4.1.3: platform + embarked tools.",
           "  mass: 31.0                     # [kg]",
           "  # ASSUMPTION: g = 10 m/s^2 (eq. 49: f_z = -310 N for 31 kg; 9.80665 would give -304.0 N).",
           "  gravity: [0.0, 0.0, -10.0]",
           "  # Process wrench, eqs. 48-49 (weight excluded): -30 N <= f_x, f_y <= 30 N; f_z = 0; moments 0.",
           f"  process_wrench_min: {_flow(task['process_wrench_min'])}   # [N, N, N, N m, N m, N m]",
           f"  process_wrench_max: {_flow(task['process_wrench_max'])}",
           "  # §4: platform axes parallel to the base axes (identity orientation).",
           "  orientation: {rpy: [0.0, 0.0, 0.0]}",
           "  # ASSUMPTION (calibrated): the paper does not give the pose-error thresholds of eqs. 8-9.",
           f"  position_error_max: {_flow(task['position_error_max'])}      # delta t_c [m]",
           f"  orientation_error_max: {_flow(task['orientation_error_max'])}      # delta phi_c [rad]",
           "",
           "environment:",
           "  # The yellow tubular structure of §4 / Fig. 10, RECONSTRUCTED (paper: 5 m long, 2 m wide at",
           "  # its extremities, 1.5 m at its centre, lies on the ground, tubes of diameter 10 cm):",
           ("  # frames of tube axes at y = -2.5, 0, +2.5; end frames 2.0 m wide x "
           f"{rec.end_height:g} m high, centre frame 1.5 m wide x {rec.centre_height:g} m high"),
           (f"  # ({'with' if rec.centre_frame else 'without'} transverse centre tubes, "
           f"{'with' if rec.floor_tubes else 'without'} floor tubes); bottom chords on the floor "
           "(axes at z = 0.05 m);"),
           "  # four chords of two straight tubes each. Each tube a capsule of radius 0.05 m.",
           "  objects:"]
    out += [f"    - {_flow(o)}" for o in environment_objects(rec)]
    pc = _path_case(case)
    out += ["", f"# Task path (§3.4, §4.1.3), generated with the structure: tubular-{pc}.path.yaml",
            f"path: tubular-{pc}.path.yaml"]
    return "\n".join(out) + "\n"


def bundled_texts(rec: Reconstruction) -> dict:
    """File name -> text of the bundled case files generated from ``rec``: the outer and inner
    problems and paths, and the finer outer grids of :data:`OUTER_GRIDS` (on P_out).
    """
    out = {f"tubular-{c}{s}": (problem_yaml if s == ".yaml" else path_yaml)(rec, c)
           for c in ("outer", "inner") for s in (".yaml", ".path.yaml")}
    out.update({f"tubular-{c}.yaml": problem_yaml(rec, c) for c in OUTER_GRIDS if c != "outer"})
    return out


# ------------------------------------------------------------------------- text constraints
def _seg_dist(P, a, b):
    ab = b - a
    t = np.clip((P - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(P - (a + t[:, None] * ab), axis=1)


def check_text_constraints(rec: Reconstruction, positions: dict) -> list:
    """Violations of the paper's text by ``rec`` and its discretized paths (empty = consistent).

    ``positions``: case -> (n_P, 3) path positions [m]. Checked: length 5 m, widths 2 / 1.5 m,
    on the ground, tube radius, point counts, every path point at least r_t + platform
    half-diagonal from every tube axis and the platform above the floor, outer via points at
    d_t from the nearest tube axis of their node.
    """
    bad = []
    nodes, tubes, _ = structure(rec)
    P = np.array(list(nodes.values()))
    if not math.isclose(np.ptp(P[:, 1]), LENGTH):
        bad.append("length")
    for f, w in (("m", END_WIDTH), ("0", CENTRE_WIDTH), ("p", END_WIDTH)):
        if not math.isclose(nodes[f"BR_{f}"][0] - nodes[f"BL_{f}"][0], w):
            bad.append(f"width {f}")
    if not math.isclose(P[:, 2].min(), R_TUBE):
        bad.append("not on the ground")
    clear = R_TUBE + PLATFORM_HALF_DIAGONAL
    for case, n in (("outer", N_OUTER), ("inner", N_INNER)):
        X = np.asarray(positions[case], float)
        if X.shape != (n, 3):
            bad.append(f"{case}: {X.shape[0]} points, expected {n}")
        dmin = min(_seg_dist(X, nodes[a], nodes[b]).min() for _, a, b in tubes)
        if dmin < clear:
            bad.append(f"{case}: a path point {dmin:.3f} m from a tube axis (< {clear:.3f})")
        if X[:, 2].min() < PLATFORM_HALF_HEIGHT:
            bad.append(f"{case}: platform below the floor")
    return bad


#: Ranges of the continuous parameters of the family (the search and the tests draw from them).
DOMAIN = {
    "end_height": (1.0, 2.5),
    "centre_height": (1.0, 2.0),
    "outer_lift_deg": (10.0, 60.0),
    "inner_offset": (0.3, 0.6),
    "inner_end_inset": (0.3, 0.8),   # >= r_t + half-diagonal from the end frames
    "position_error_max": (0.0005, 0.005),
    "orientation_error_max": (0.005, 0.05),
}


def domain_violations(rec: Reconstruction) -> list:
    """Why ``rec`` is not a member of the family (empty = member): ranges of :data:`DOMAIN`,
    P_out connected (the chords need the end frames or the centre frame), the inner path's upper
    via points above its lower ones in every frame.
    """
    bad = []
    for k, (lo, hi) in DOMAIN.items():
        v = getattr(rec, k)
        if v is not None and not lo <= v <= hi:
            bad.append(f"{k}={v} outside [{lo}, {hi}]")
    clear = (R_TUBE + PLATFORM_HALF_DIAGONAL) * math.sqrt(2.0)
    if rec.inner_offset_mode == "axis" and rec.inner_offset < clear:
        # a corner via point d from the node is only d / sqrt(2) from the two tubes meeting there
        bad.append(f"inner_offset={rec.inner_offset} < {clear:.3f}: closer than the platform's "
                   "half-diagonal to a tube (offset_mode axis)")
    if not (rec.outer_end_frames or rec.centre_frame):
        bad.append("P_out follows only the chords: not connected")
    if not (rec.outer_floor_chords or rec.outer_end_frames or rec.centre_frame):
        bad.append("P_out follows only the top chords")
    modes = (rec.outer_offset_mode, rec.inner_offset_mode)
    if rec.outer_offset_mode not in ("planes", "axis", "tubes") or \
            rec.inner_offset_mode not in ("planes", "axis"):
        bad.append(f"offset modes {modes}")
    else:
        v = via_points(rec, "inner")
        for f in ("m", "0", "p"):
            if v[f"TL_{f}"][2] < v[f"BL_{f}"][2] + 0.1:
                bad.append(f"inner via points of frame {f} inverted (structure too low for the offset)")
    return bad
