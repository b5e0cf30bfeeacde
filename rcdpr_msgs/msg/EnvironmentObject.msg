# One obstacle of the robot environment (paper §3.5.3), either a primitive or a triangle mesh,
# placed by `pose` in the base frame F_b. Exactly one of primitive / mesh is used, per `kind`.

uint8 KIND_PRIMITIVE = 0
uint8 KIND_MESH = 1

uint8 kind                               # KIND_PRIMITIVE or KIND_MESH
string name                              # optional label, for error messages and markers
shape_msgs/SolidPrimitive primitive      # BOX, SPHERE, CYLINDER or CAPSULE [m]
shape_msgs/Mesh mesh                     # triangles, vertices in the object frame [m]
geometry_msgs/Pose pose                  # object frame in the base frame [m]
