# The paper's numerical experiment (config/paper.yaml) on the paper's robot simulated in MuJoCo
# (paper_robot.xml: real wheels with contact, two ball casters). The controllers are the
# paper's, unchanged; model.* is what `wmr-robot describe paper_robot.xml` computes from the
# MJCF (the paper's m, J, r, R). docs/robots.md compares the two engines.
/**:
  ros__parameters:
    model:                      # the controllers' nominal model: wmr-robot describe paper_robot.xml
      mass: 4.0                 # rolling mass m [kg]
      inertia: 2.5              # yaw inertia J about the axle centre [kg m^2]
      wheel_radius: 0.1         # r [m]
      half_track: 0.4           # R [m]
    trajectory:
      name: rose
      rose:
        petal_length: 3.0                   # kappa_1 [m]
        angular_rate: 0.06981317007977318   # kappa_2 = pi/45 [rad/s]
        petal_factor: 3
    timing:
      inner_period: 0.01        # inner loop 100 Hz (ours; the paper gives no rate)
      outer_period: 0.2         # h [s], the LMPC's sampling time
      command_ramp: 0.1         # smoothstep of each new desired velocity (ours)

/**/lmpc:
  ros__parameters:
    controller: lmpc-triggered
    plan_poses: unicycle        # poses on desired_plan (ours, docs/dual-loop.md)
    lmpc:
      prediction_horizon: 20    # N_p
      control_horizon: 6        # N_c
      constraint_horizon: 0     # 0: the constraints cover N_c steps
      laguerre_terms: 8         # N (paper: 8-10)
      laguerre_pole: 0.8        # alpha (paper: 0.75-0.95)
      state_weights: [1.0, 1.0, 1.0]   # Q = C^T C
      input_weight: 0.5         # a
      v_max: 0.8                # |v|max [m/s]
      omega_max: 1.0            # paper 0.3 makes its own rose infeasible (docs/paper.md)
      dv_max: 0.2               # Delta eta bounds
      domega_max: 0.5
      constraint_on: command
      linearisation: frozen     # A_h, B_h held over the horizon, as the paper assumes
      discretisation: midpoint
      terminal_constraint: false
      solver: clarabel
      unconstrained_shortcut: true
    trigger:
      kappa: 2.0                # kappa (paper, after its Ref. 34)
      mismatch_bound: 0.002     # rho [m/s] (ours)

/**/force_controller:
  ros__parameters:
    eso:
      linear: {velocity_gain: 30.0, disturbance_gain: 255.0}    # beta_1, beta_2 (our reading)
      angular: {velocity_gain: 30.0, disturbance_gain: 255.0}   # beta_3, beta_4
      sigma: 0.5                # (ours)
      delta: 0.01               # (ours)
      substep: 0.002
      torque_lag: 0.0           # the wheel drives' lag the observer assumes (ours; 0: none)
      # The paper's observer starts 0.5 off the true disturbance on both channels: the true
      # -M^-1 tau_d at t = 0 is [-10/4, -10/2.5] = [-2.5, -4.0].
      initial_disturbance: [-2.0, -3.5]
    aismc:
      linear: {surface_gain: 4.0}    # p_v
      angular: {surface_gain: 6.0}   # p_omega
      sigma: 0.5
      delta: 0.01               # delta_2
      adaptation_rate: 0.01     # rho
      gamma_initial: 0.5        # (ours)
      gamma_max: 20.0           # (ours)
      boundary_layer: 0.02      # (ours)
      disturbance_compensation: true
    schedule:
      follow_plan: true         # follow the stored sequence when messages are late or lost
      command_timeout: 0.5      # [s] then bring the robot to rest
      stop_deceleration: [0.5, 1.0]
      max_open_loop: 1.2        # [s] N_c h: no longer than the LMPC's constrained rows
    limits:                     # the inner loop's own bounds on what it tracks
      v_max: 0.8                # as the LMPC's
      omega_max: 1.0
      acceleration: 4.0         # [m/s^2], above what the paper's scenario asks (3)
      angular_acceleration: 10.0   # [rad/s^2] (7.5)
      overspeed: 0.1            # no torque drives a velocity 10 % past its bound further
      overspeed_time: 0.1       # and one past it is brought back over 0.1 s (ours)
    pose_feedback:              # on-board correction toward the plan's poses (ours; off: the paper)
      enabled: false
      k_x: 10.0                 # Kanayama's gains, about the plan's nominal pose
      k_y: 64.0
      k_theta: 16.0
    torque_limit: 20.0          # [N m]

/**/plant_sim:
  ros__parameters:
    plant:
      engine: mujoco            # the MJCF robot in MuJoCo (docs/robots.md)
      mujoco:
        model: paper_robot.xml   # relative to this file's folder
        base_body: base_link
        wheel_joints: [left_wheel_joint, right_wheel_joint]
        timestep: 0.0           # 0: the file's (1 ms)
    disturbance:
      sinusoid:                 # tau_d1 = tau_d2 = 8 sin(0.5 t) + 10 cos(0.5 t)
        enabled: true
        sin_amplitude: 8.0
        cos_amplitude: 10.0
        frequency: 0.5
        channel: both
      pulse:                    # F exp(-(t - m_u)^2 / (2 m_p^2)) on the angular channel
        enabled: true
        amplitude: 10.0
        mean: 30.0
        std: 0.1
        channel: angular
      bias: {enabled: false, force: [0.0, 0.0]}
      noise: {enabled: false, std: [0.0, 0.0], period: 0.01, seed: 0}
    initial_error: [-0.5, 0.5, 0.1]   # q~(0) = q_r(0) - q(0)
    initial_velocity: [0.0, 0.0]
