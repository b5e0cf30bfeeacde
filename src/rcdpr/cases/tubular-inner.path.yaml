# Inner task path P_in of the case study (paper §4.1.3): Eulerian cycle over the inner faces of
# the tubular structure.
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
# Inner path: faces used = top, left, right AND bottom (inward normals), d = 0.4 m.
#   ASSUMPTION: d_t = 0.8 m does not fit inside (centre half-width 0.75 m), so the inner offset
#   is 0.4 m: the centre via points are 0.40 m from the posts and the top tube and 0.35 m from
#   the symmetry plane x = 0 (0.70 m apart). The bottom face is used for the offset only (its
#   tubes are not covered): the lower via points are lifted to z = 0.45 m, i.e. 0.4 m above the
#   bottom tubes instead of lying on them. At the end frames the via points stick out of the
#   end planes by 0.04-0.12 m (the top and lateral faces are inclined).
# Route: Eulerian cycle (closed: true) from BL_m; the postman repeats the five frame tubes
#   BL_0-TL_0, BR_0-TR_0, TL_0-TR_0, TL_m-TR_m, TL_p-TR_p: 22 traversals, 23 visits.
# Discretization: 500 points (paper), via-point visits included (the start is also the last point).

via_points:
  BL_m: [-0.6020, -2.5398, 0.4500]
  BR_m: [0.6020, -2.5398, 0.4500]
  TL_m: [-0.6096, -2.6160, 1.6653]
  TR_m: [0.6096, -2.6160, 1.6653]
  BL_0: [-0.3480, 0.0000, 0.4500]
  BR_0: [0.3480, 0.0000, 0.4500]
  TL_0: [-0.3480, 0.0000, 1.1421]
  TR_0: [0.3480, 0.0000, 1.1421]
  BL_p: [-0.6020, 2.5398, 0.4500]
  BR_p: [0.6020, 2.5398, 0.4500]
  TL_p: [-0.6096, 2.6160, 1.6653]
  TR_p: [0.6096, 2.6160, 1.6653]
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
start: BL_m
closed: true
supplementary: repeat   # repeat segments of the structure, never cut through it
n_points: 500
route: 0
