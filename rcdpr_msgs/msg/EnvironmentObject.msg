# One obstacle of the robot environment (paper §3.5.3): a solid primitive or a triangle mesh,
# placed by `pose` (object frame -> base frame F_b). Exactly one of primitive / mesh is used,
# selected by `kind`.
# Primitives follow shape_msgs/SolidPrimitive conventions (centred at the object-frame origin,
# cylinder axis along z). KIND_CAPSULE, which SolidPrimitive lacks, reuses the CYLINDER
# dimensions: the segment of length dimensions[CYLINDER_HEIGHT] along z, centred at the origin,
# swept by a ball of radius dimensions[CYLINDER_RADIUS] (so the capsule is h + 2 r long).
# Supported primitive types: BOX, SPHERE, CYLINDER (CONE and PRISM are refused, INVALID_PROBLEM).
# Invariant: all values finite, dimensions > 0, mesh triangles index existing vertices.

# Values of kind
uint8 KIND_PRIMITIVE = 0
uint8 KIND_MESH = 1
uint8 KIND_CAPSULE = 2

uint8 kind                               # KIND_*
string name                              # optional label, used in error messages and markers
shape_msgs/SolidPrimitive primitive      # KIND_PRIMITIVE / KIND_CAPSULE: type and dimensions [m]
shape_msgs/Mesh mesh                     # KIND_MESH: triangles, vertices in the object frame [m]
geometry_msgs/Pose pose                  # object frame in the base frame [m]; all-zero quaternion = identity
