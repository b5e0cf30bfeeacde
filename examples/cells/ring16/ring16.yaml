# A 16-cable ring robot (not the paper's case): 8 cables from an upper ring and 8 from a lower
# ring hold a 40 kg cylindrical platform above a central column. The upper cables are twisted
# about z alternately by -15 deg and +15 deg (anchor at k * 45 deg, exit point at k * 45 -+ 15 deg)
# so that the robot resists a moment about z; the lower cables are radial. (Twisting all cables
# of a ring by the same angle puts them on one regulus of a hyperboloid, and two such coaxial
# reguli leave the wrench matrix nearly rank 5: try it.) The design parameters are the ring
# radius and the upper ring's height.
# Units SI (m, kg, N, N m, rad); base frame z up, origin on the floor at the ring centre.
# Ring coordinates: cNN = cos(NN deg), sNN = sin(NN deg) (the expression language has no
# functions, so they are constants).
name: ring16
description: >-
  16-cable ring robot, two rings of 8 exit points, 40 kg platform, central column;
  16 configurations x 200 path points.

robot:
  # platform: two rings of 8 anchors, radius 0.20 m, at z = +-0.10 m (platform frame)
  anchors:
    - [ 0.20000,  0.00000,  0.10]   # upper ring, 0 deg
    - [ 0.14142,  0.14142,  0.10]   # 45
    - [ 0.00000,  0.20000,  0.10]   # 90
    - [-0.14142,  0.14142,  0.10]   # 135
    - [-0.20000,  0.00000,  0.10]   # 180
    - [-0.14142, -0.14142,  0.10]   # 225
    - [ 0.00000, -0.20000,  0.10]   # 270
    - [ 0.14142, -0.14142,  0.10]   # 315
    - [ 0.18478,  0.07654, -0.10]   # lower ring, 22.5 deg
    - [ 0.07654,  0.18478, -0.10]   # 67.5
    - [-0.07654,  0.18478, -0.10]   # 112.5
    - [-0.18478,  0.07654, -0.10]   # 157.5
    - [-0.18478, -0.07654, -0.10]   # 202.5
    - [-0.07654, -0.18478, -0.10]   # 247.5
    - [ 0.07654, -0.18478, -0.10]   # 292.5
    - [ 0.18478, -0.07654, -0.10]   # 337.5
  cable_diameter: 0.004
  stiffness_model: constant
  stiffness: 200.0e+3
  tension_min: 5.0
  tension_max: 2000.0

layout:
  constants:
    zl: 0.4
    c15: 0.96593
    s15: 0.25882
    c30: 0.86603
    s30: 0.5
    c22: 0.92388
    s22: 0.38268
  base:
    min: [-3.0, -3.0, 0.0]
    max: [ 3.0,  3.0, 3.5]
  parameters:                    # 4 x 4 = 16 configurations
    R:
      description: radius of both exit-point rings
      values: [2.0, 2.25, 2.5, 2.75]
    zh:
      description: height of the upper ring
      values: [2.6, 2.8, 3.0, 3.2]
  exit_points:
    # upper ring: anchor at k * 45 deg -> exit point at k * 45 + 15 deg (k even), - 15 deg (k odd)
    - [ R*c15,  R*s15, zh]     # 15 deg
    - [ R*c30,  R*s30, zh]     # 30
    - [-R*s15,  R*c15, zh]     # 105
    - [-R*s30,  R*c30, zh]     # 120
    - [-R*c15, -R*s15, zh]     # 195
    - [-R*c30, -R*s30, zh]     # 210
    - [ R*s15, -R*c15, zh]     # 285
    - [ R*s30, -R*c30, zh]     # 300
    # lower ring: radial, anchor and exit point at k * 45 + 22.5 deg
    - [ R*c22,  R*s22, zl]     # 22.5
    - [ R*s22,  R*c22, zl]     # 67.5
    - [-R*s22,  R*c22, zl]     # 112.5
    - [-R*c22,  R*s22, zl]     # 157.5
    - [-R*c22, -R*s22, zl]     # 202.5
    - [-R*s22, -R*c22, zl]     # 247.5
    - [ R*s22, -R*c22, zl]     # 292.5
    - [ R*c22, -R*s22, zl]     # 337.5

task:
  mass: 40.0
  process_wrench_min: [-30.0, -30.0, 0.0, 0.0, 0.0, 0.0]
  process_wrench_max: [ 30.0,  30.0, 0.0, 0.0, 0.0, 0.0]
  orientation: {rpy: [0.0, 0.0, 0.0]}
  position_error_max: 0.002
  orientation_error_max: 0.01

environment:
  objects:
    - type: cylinder
      name: column
      p0: [0.0, 0.0, 0.0]
      p1: [0.0, 0.0, 1.2]
      radius: 0.25

path:                            # a circle of radius 0.8 m around the column, 1.6 m high
  via_points:
    P0: [ 0.8,     0.0,    1.6]
    P1: [ 0.56569, 0.56569, 1.6]
    P2: [ 0.0,     0.8,    1.6]
    P3: [-0.56569, 0.56569, 1.6]
    P4: [-0.8,     0.0,    1.6]
    P5: [-0.56569, -0.56569, 1.6]
    P6: [ 0.0,    -0.8,    1.6]
    P7: [ 0.56569, -0.56569, 1.6]
  segments: [[P0, P1], [P1, P2], [P2, P3], [P3, P4], [P4, P5], [P5, P6], [P6, P7], [P7, P0]]
  n_points: 200
