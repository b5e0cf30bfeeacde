# Outer task path P_out of the case study (paper §4.1.3, Figs. 14-15): the platform CoM follows
# the outer faces of the tubular structure at the offset d_t = 0.8 m from the tube axes.
# Construction (docs/path.md, checked by tests/test_path.py::test_bundled_via_points_follow_construction):
#   Structure (agreed reconstruction, /tmp/structure.md): long axis y, three square frames of tube
#   axes at y = -2.5 (suffix _m), 0 (_0), +2.5 (_p); end frames 2.0 x 2.0 m, centre 1.5 x 1.5 m;
#   bottom chords on the floor at z = r_t = 0.05 m. Structure nodes = frame corners BL, BR, TL, TR
#   (Bottom/Top, Left x<0 / Right x>0), e.g. TR_0 = (0.75, 0, 1.55).
#   Faces: top, left, right (two planar trapezoids each, one per half y<0 / y>0) and bottom.
#   Via point of a node = node + delta, delta = pinv(N) (d 1): N stacks the unit normals of the
#   faces used (see below) that contain the node, so the via point lies at distance d from
#   every one of those face planes (exact where consistent, minimum-norm otherwise; at the
#   centre frame it is exact by symmetry, at the end frames delta is in the span of the normals).
#   Segments = the 17 tubes of the top and lateral faces: 8 chord tubes (BL, BR, TL, TR between
#   consecutive frames) + per frame the top tube TL-TR and the two posts BL-TL, BR-TR. The three
#   bottom tubes BL-BR lie on the ground (bottom face not treated) and are not covered.
#   Coordinates rounded to 0.1 mm. Every path point stays in the base box and >= 0.3 m from
#   every tube axis (tested).
# Outer path: faces used = top, left, right (outward normals), d = d_t = 0.8 m. The bottom face
#   lies on the ground, so at the lower (bottom-chord) nodes the lateral normals are turned up
#   by 30 deg towards +z: the via point stays 0.8 m from the bottom chord's axis, 0.69 m out and
#   0.40 m up (z = 0.45 m); their horizontal distance to the posts is then
#   0.8 cos 30 deg = 0.69 m, the closest approach of the path to any tube. ASSUMPTION: offsetting them horizontally only would put the
#   platform CoM 5 cm above the floor with its lower anchors (b_i z = -h_p/2 = -0.125 m) below
#   it; every configuration was infeasible there (runs of < h1 = 20 feasible points), so no
#   plan could cover those legs.
# Route: open Eulerian path (closed: false), as the paper's P_out. The postman leaves the two
#   odd via points BL_0, BR_0 as the ends and repeats the end top tubes TL_m-TR_m, TL_p-TR_p:
#   19 traversals, 20 via-point visits (the paper's Fig. 15 has 23 visits for its own, not
#   published, segment set; our reconstruction differs).
# Discretization: 450 points (paper), via-point visits included.

via_points:
  BL_m: [-1.6894, -2.4311, 0.4500]
  BR_m: [1.6894, -2.4311, 0.4500]
  TL_m: [-1.7808, -2.2680, 2.8194]
  TR_m: [1.7808, -2.2680, 2.8194]
  BL_0: [-1.4445, 0.0000, 0.4530]
  BR_0: [1.4445, 0.0000, 0.4530]
  TL_0: [-1.5540, -0.0000, 2.3658]
  TR_0: [1.5540, 0.0000, 2.3658]
  BL_p: [-1.6894, 2.4311, 0.4500]
  BR_p: [1.6894, 2.4311, 0.4500]
  TL_p: [-1.7808, 2.2680, 2.8194]
  TR_p: [1.7808, 2.2680, 2.8194]
segments:
  # chords (longitudinal tubes), y = -2.5 -> 0 -> +2.5
  - [BL_m, BL_0]
  - [BL_0, BL_p]
  - [BR_m, BR_0]
  - [BR_0, BR_p]
  - [TL_m, TL_0]
  - [TL_0, TL_p]
  - [TR_m, TR_0]
  - [TR_0, TR_p]
  # frame tubes: top tube, left post, right post per frame
  - [TL_m, TR_m]
  - [BL_m, TL_m]
  - [BR_m, TR_m]
  - [TL_0, TR_0]
  - [BL_0, TL_0]
  - [BR_0, TR_0]
  - [TL_p, TR_p]
  - [BL_p, TL_p]
  - [BR_p, TR_p]
closed: false
supplementary: repeat   # repeat segments of the structure, never cut through it
n_points: 450
route: 0
