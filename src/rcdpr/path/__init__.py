"""Task path of the moving-platform CoM: via points and segments -> Chinese postman ->
Eulerian trail -> discretized poses (paper §3.4, Fig. 5; case study §4.1.3, Figs. 14-15).

The user gives a set of via points and the segments between them that the platform CoM must
follow (a route-inspection problem, paper ref. [28]). The segment graph is made Eulerian by
adding the cheapest *supplementary segments* (Chinese postman: minimum-weight perfect matching
of the odd-degree via points), an Eulerian cycle or path is extracted (Fleury's algorithm as in
the paper; networkx's Hierholzer implementation is used as a cross-check) and the route is
discretized into ``n_P`` poses ``P_i`` by arc length, keeping every via-point visit as a path
point. See ``docs/path.md`` for the decisions (supplementary segments, revisits, ties).
"""


from rcdpr.path.discretize import Path, build_path
from rcdpr.path.route import fleury, is_euler_trail, networkx_trail, postman_augmentations
from rcdpr.path.spec import OrientationOverride, PathSpec, load_path_spec

__all__ = ["OrientationOverride", "PathSpec", "Path", "build_path", "load_path_spec",
           "fleury", "networkx_trail", "is_euler_trail", "postman_augmentations"]
