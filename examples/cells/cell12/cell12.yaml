# A user's 12-cable RCDPR (not the paper's case): two sets of 6 cables carry an 80 kg
# platform through a 6 m x 4 m x 3.5 m cell with an L-shaped machine tool (STL mesh,
# machine.stl, written by make_machine_stl.py) and a cabinet. The upper set hangs from a
# ceiling frame of adjustable height, the lower set pulls towards the side walls at an
# adjustable height.
# Units SI (m, kg, N, N m, rad); base frame z up, origin on the floor at the cell centre.
name: cell12
description: >-
  12-cable RCDPR, two sets of 6 cables (ceiling set, wall set), 80 kg platform, an L-shaped
  machine given as an STL mesh and a cabinet; 540 configurations x 245 path points.

robot:
  # platform 0.50 x 0.40 x 0.30 m (platform frame F_p, origin at the CoM)
  anchors:
    # upper set: the top face's corners and the middles of its long edges
    - [-0.25, -0.20,  0.15]   # u1
    - [ 0.25, -0.20,  0.15]   # u2
    - [ 0.25,  0.20,  0.15]   # u3
    - [-0.25,  0.20,  0.15]   # u4
    - [ 0.00, -0.20,  0.15]   # u5
    - [ 0.00,  0.20,  0.15]   # u6
    # lower set: the bottom face's corners and the middles of its short edges
    - [-0.25, -0.20, -0.15]   # l1
    - [ 0.25, -0.20, -0.15]   # l2
    - [ 0.25,  0.20, -0.15]   # l3
    - [-0.25,  0.20, -0.15]   # l4
    - [ 0.25,  0.00, -0.15]   # l5
    - [-0.25,  0.00, -0.15]   # l6
  cable_diameter: 0.005          # 5 mm
  stiffness_model: constant
  stiffness: 300.0e+3            # k_i [N/m]
  tension_min: 10.0              # keep every cable taut [N]
  structural_tension_max: 20000.0
  tension_safety_factor: 5.0     # -> tau_max1 = 4000 N
  motor:                         # -> tau_max2 = 2 * 10 * 20 / 0.12 = 3333 N = tau_max
    torque: 20.0
    nominal_speed_rpm: 3000
    gearbox_ratio: 10
    winch_diameter: 0.12

layout:
  constants: {L: 6.0, W: 4.0, H: 3.5}
  base:
    min: [-L/2, -W/2, 0.0]
    max: [ L/2,  W/2, H]
  parameters:                    # 3 x 5 x 6 x 6 = 540 configurations (ys varies fastest)
    xs:
      description: inward shift along x of the ceiling set's corner exit points
      values: [0.0, 0.5, 1.0]
    zh:
      description: height of the ceiling frame (upper set)
      values: [2.6, 2.8, 3.0, 3.2, 3.4]
    zl:
      description: height of the wall pulleys (lower set)
      values: [0.4, 0.6, 0.8, 1.0, 1.2, 1.4]
    ys:
      description: shift along y of the lower set's corner exit points, towards the middle
      values: [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
  exit_points:
    - [-L/2 + xs, -W/2, zh]      # u1
    - [ L/2 - xs, -W/2, zh]      # u2
    - [ L/2 - xs,  W/2, zh]      # u3
    - [-L/2 + xs,  W/2, zh]      # u4
    - [0.0, -W/2, zh]            # u5
    - [0.0,  W/2, zh]            # u6
    - [-L/2, -W/2 + ys, zl]      # l1
    - [ L/2, -W/2 + ys, zl]      # l2
    - [ L/2,  W/2 - ys, zl]      # l3
    - [-L/2,  W/2 - ys, zl]      # l4
    - [ L/2, 0.0, zl]            # l5
    - [-L/2, 0.0, zl]            # l6

task:
  mass: 80.0                     # [kg]
  # process wrench of a grinding spindle, weight excluded: 8 vertices
  process_wrench_min: [-50.0, -50.0, -30.0, 0.0, 0.0, 0.0]
  process_wrench_max: [ 50.0,  50.0,  30.0, 0.0, 0.0, 0.0]
  orientation: {rpy: [0.0, 0.0, 0.0]}
  position_error_max: 0.002      # [m]
  orientation_error_max: 0.01    # [rad]

environment:
  objects:
    - type: mesh                 # the L-shaped machine: 1.6 m bed, 0.7 m high; 1.2 m column
      name: machine              # at x in [-1.6, -1.1]; 1.0 m deep (y in [-0.9, 0.1])
      file: machine.stl
      pose: {position: [-1.6, -0.9, 0.0]}
    - type: box
      name: cabinet
      size: [0.8, 0.6, 2.0]
      pose: {position: [1.8, 1.65, 1.0]}

path:                            # a loop around the machine, and across its bed
  via_points:
    A: [-2.0, -1.3, 1.5]
    B: [ 0.8, -1.3, 1.5]
    C: [ 0.8,  1.0, 1.8]
    D: [-2.0,  1.0, 1.8]
    E: [-0.5, -0.4, 1.6]
  segments: [[A, B], [B, C], [C, D], [D, A], [C, E], [E, B]]
  n_points: 245
