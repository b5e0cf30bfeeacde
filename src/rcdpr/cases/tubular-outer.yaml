# Case study of Gagliardini et al. 2016, §4: RCDPR layout for the OUTER faces of the tubular
# structure (§4.1.2, Fig. 12, eqs. 33-40): 4 design parameters v1..v4, 14,400 configurations.
# Units: SI (m, N, kg, Pa, N/m, rad). Frames: base frame F_b with z up, origin on the floor at the
# centre of the 7 m (y) x 4.5 m (x) base. Everything not stated in the paper is marked ASSUMPTION.
name: tubular-outer
description: >-
  Gagliardini et al. 2016, section 4: 8-cable RCDPR painting/sandblasting the outer faces of a
  5 m tubular structure; parallelepiped exit-point layout with parameters v1..v4 (eqs. 33-40).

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

layout:
  # Base of the robot (§4.1.1): l_s = 7 m (along y_b), w_s = 4.5 m (along x_b), h_s = 4 m.
  constants: {ls: 7.0, ws: 4.5, hs: 4.0}
  base:
    min: [-ws/2, -ls/2, 0.0]
    max: [ ws/2,  ls/2, hs]
  # Design parameters and value sets, eqs. 37-40 (declared order v1, v2, v3, v4 = index order,
  # v4 varies fastest). v1, v3: x of the two vertical planes of exit points; v2, v4: heights.
  # Pulleys move on sliding bars in steps of 0.25 m (§4.1.1).
  parameters:
    v1:
      description: x of exit points A1-A4 (eq. 37)
      values: [-2.10, -1.85, -1.60, -1.35, -1.10, 1.10, 1.35, 1.60, 1.85, 2.10]
    v2:
      description: z of exit points A2, A4, A6, A8 (eq. 38)
      values: [0.10, 0.35, 0.60, 0.85, 1.10, 1.90, 2.15, 2.40, 2.65, 2.90, 3.15, 3.40]
    v3:
      description: x of exit points A5-A8 (eq. 39)
      values: [-2.10, -1.85, -1.60, -1.35, -1.10, 1.10, 1.35, 1.60, 1.85, 2.10]
    v4:
      description: z of exit points A1, A3, A5, A7 (eq. 40)
      values: [0.10, 0.35, 0.60, 0.85, 1.10, 1.90, 2.15, 2.40, 2.65, 2.90, 3.15, 3.40]
  # Exit points a_i^b, eqs. 33-36 (10 x 12 x 10 x 12 = 14,400 configurations).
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

task:
  # §4.1.3: platform + embarked tools.
  mass: 31.0                     # [kg]
  # ASSUMPTION: g = 10 m/s^2. The paper's eq. 49 gives f_z = -310 N for 31 kg, which implies
  # g = 10 m/s^2 (standard gravity 9.80665 would give -304.0 N). We reproduce the paper.
  gravity: [0.0, 0.0, -10.0]
  # Process wrench, eqs. 48-49 (weight excluded; it is added from mass * gravity):
  # -30 N <= f_x, f_y <= 30 N; process f_z = 0; moments m_x = m_y = m_z = 0.
  # This gives 4 vertices of the required wrench set, all with f_z = -310 N.
  process_wrench_min: [-30.0, -30.0, 0.0, 0.0, 0.0, 0.0]   # [N, N, N, N m, N m, N m]
  process_wrench_max: [ 30.0,  30.0, 0.0, 0.0, 0.0, 0.0]
  # §4: platform axes parallel to the base axes (identity orientation).
  orientation: {rpy: [0.0, 0.0, 0.0]}
  # ASSUMPTION (knob): the paper does not give the pose-error thresholds of eqs. 8-9.
  # We use 1 mm per axis and 0.01 rad per axis. Change them here.
  position_error_max: [0.001, 0.001, 0.001]      # delta t_c [m]
  orientation_error_max: [0.01, 0.01, 0.01]      # delta phi_c [rad]

environment:
  # The yellow tubular structure of §4 / Fig. 10, RECONSTRUCTED (the paper only says: 5 m long,
  # 2 m wide at its extremities, 1.5 m wide at its centre, lies on the ground, tubes of
  # diameter 10 cm). Assumptions (agreed reconstruction, see cases/README.md):
  # - long axis along y_b, centred at the origin, y in [-2.5, 2.5];
  # - three square frames of tube axes at y = -2.5, 0, +2.5; height = width (assumption):
  #   end frames 2.0 m x 2.0 m, centre frame 1.5 m x 1.5 m;
  # - it lies on the ground: the bottom tubes' axes are at z = r_t = 0.05 m in all frames, so
  #   the end frames span x in [-1, 1], z in [0.05, 2.05], the centre frame x in [-0.75, 0.75],
  #   z in [0.05, 1.55];
  # - four longitudinal chords at the corners, each two straight tubes (end -> centre -> end);
  # - 3 x 4 + 4 x 2 = 20 tubes, each a capsule of radius r_t = 0.05 m around its axis.
  objects:
    # --- south end frame (y = -2.5): 2.0 m x 2.0 m square of tube axes
    - {type: capsule, name: frame-s-bottom, p0: [-1, -2.5, 0.05], p1: [1, -2.5, 0.05], radius: 0.05}
    - {type: capsule, name: frame-s-top, p0: [-1, -2.5, 2.05], p1: [1, -2.5, 2.05], radius: 0.05}
    - {type: capsule, name: frame-s-left, p0: [-1, -2.5, 0.05], p1: [-1, -2.5, 2.05], radius: 0.05}
    - {type: capsule, name: frame-s-right, p0: [1, -2.5, 0.05], p1: [1, -2.5, 2.05], radius: 0.05}
    # --- centre frame (y = 0): 1.5 m x 1.5 m square of tube axes
    - {type: capsule, name: frame-c-bottom, p0: [-0.75, 0, 0.05], p1: [0.75, 0, 0.05], radius: 0.05}
    - {type: capsule, name: frame-c-top, p0: [-0.75, 0, 1.55], p1: [0.75, 0, 1.55], radius: 0.05}
    - {type: capsule, name: frame-c-left, p0: [-0.75, 0, 0.05], p1: [-0.75, 0, 1.55], radius: 0.05}
    - {type: capsule, name: frame-c-right, p0: [0.75, 0, 0.05], p1: [0.75, 0, 1.55], radius: 0.05}
    # --- north end frame (y = +2.5): 2.0 m x 2.0 m square of tube axes
    - {type: capsule, name: frame-n-bottom, p0: [-1, 2.5, 0.05], p1: [1, 2.5, 0.05], radius: 0.05}
    - {type: capsule, name: frame-n-top, p0: [-1, 2.5, 2.05], p1: [1, 2.5, 2.05], radius: 0.05}
    - {type: capsule, name: frame-n-left, p0: [-1, 2.5, 0.05], p1: [-1, 2.5, 2.05], radius: 0.05}
    - {type: capsule, name: frame-n-right, p0: [1, 2.5, 0.05], p1: [1, 2.5, 2.05], radius: 0.05}
    # --- four longitudinal chords, each two straight tubes: end frame -> centre -> end frame
    - {type: capsule, name: chord-bl-south, p0: [-1, -2.5, 0.05], p1: [-0.75, 0, 0.05], radius: 0.05}
    - {type: capsule, name: chord-bl-north, p0: [-0.75, 0, 0.05], p1: [-1, 2.5, 0.05], radius: 0.05}
    - {type: capsule, name: chord-br-south, p0: [1, -2.5, 0.05], p1: [0.75, 0, 0.05], radius: 0.05}
    - {type: capsule, name: chord-br-north, p0: [0.75, 0, 0.05], p1: [1, 2.5, 0.05], radius: 0.05}
    - {type: capsule, name: chord-tl-south, p0: [-1, -2.5, 2.05], p1: [-0.75, 0, 1.55], radius: 0.05}
    - {type: capsule, name: chord-tl-north, p0: [-0.75, 0, 1.55], p1: [-1, 2.5, 2.05], radius: 0.05}
    - {type: capsule, name: chord-tr-south, p0: [1, -2.5, 2.05], p1: [0.75, 0, 1.55], radius: 0.05}
    - {type: capsule, name: chord-tr-north, p0: [0.75, 0, 1.55], p1: [1, 2.5, 2.05], radius: 0.05}

# Task path (§3.4, §4.1.3): via points and segments on the outer faces at d_t = 0.8 m from the
# tube axes; owned by the path module (rcdpr.path.PathSpec), kept in its own file.
path: tubular-outer.path.yaml
