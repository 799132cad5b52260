# Every controller under every scenario family, 20 seeds per cell, 60 s per run (11 families
# x the controllers below x 20 seeds; docs/dual-loop.md has the results).
#   wmr-campaign --spec config/campaigns/robustness.yaml --out results/campaign-robustness
# A seed draws the same robot, disturbance, link and reference for every controller, so the
# controllers are compared on the same cases. Format: docs/campaigns.md.
parameter_file: ../paper.yaml
duration: 60.0
runs_per_cell: 20
failure:
  bounds: {max_position_error_after_10s_m: 0.5}
controllers:
  - name: lmpc-triggered
    overrides: {lmpc: {controller: lmpc-triggered}}
  - name: lmpc
    overrides: {lmpc: {controller: lmpc}}
  - name: mpc
    overrides: {lmpc: {controller: mpc}}
  # The baselines (docs/baselines.md): Kanayama's law at the inner rate over either inner
  # loop, the nonlinear MPC, and the paper's outer loop over the PI inner loop.
  - name: kanayama
    overrides: {shared: {timing.outer_period: 0.01, timing.command_ramp: 0.0},
                lmpc: {controller: kanayama}}
  - name: kanayama-pi
    overrides: {shared: {timing.outer_period: 0.01, timing.command_ramp: 0.0},
                lmpc: {controller: kanayama}, force_controller: {inner: pi}}
  - name: nmpc
    overrides: {lmpc: {controller: nmpc}}
  - name: lmpc-triggered-pi
    overrides: {lmpc: {controller: lmpc-triggered}, force_controller: {inner: pi}}
  # The dual loop's variants (docs/dual-loop.md): on-board pose feedback around the plan
  # (pf), and a faster outer rate with the horizons, increment bounds and Laguerre pole
  # scaled to keep their meaning in seconds (N_p h = 4 s, N_c h = 1.2 s, 1 m/s^2 and
  # 2.5 rad/s^2 per step, alpha^(1/h) as at 0.2 s).
  - name: lmpc-triggered-pf
    overrides: {lmpc: {controller: lmpc-triggered},
                force_controller: {pose_feedback.enabled: true}}
  - name: lmpc-triggered-h0.1
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc: {controller: lmpc-triggered, lmpc.prediction_horizon: 40,
             lmpc.control_horizon: 12, lmpc.dv_max: 0.1, lmpc.domega_max: 0.25,
             lmpc.laguerre_pole: 0.8944}
  - name: lmpc-triggered-pf-h0.1
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc: {controller: lmpc-triggered, lmpc.prediction_horizon: 40,
             lmpc.control_horizon: 12, lmpc.dv_max: 0.1, lmpc.domega_max: 0.25,
             lmpc.laguerre_pole: 0.8944}
      force_controller: {pose_feedback.enabled: true}
  - name: lmpc-triggered-pf-h0.05
    overrides:
      shared: {timing.outer_period: 0.05, timing.command_ramp: 0.025}
      lmpc: {controller: lmpc-triggered, lmpc.prediction_horizon: 80,
             lmpc.control_horizon: 24, lmpc.dv_max: 0.05, lmpc.domega_max: 0.125,
             lmpc.laguerre_pole: 0.9457}
      force_controller: {pose_feedback.enabled: true}
  # The plans carry the reference's poses instead of the unicycle's under the commands
  # (lmpc: plan_poses: reference): the pose feedback holds the robot to the reference, the
  # planned commands its feed-forward (pfr).
  - name: lmpc-triggered-pfr
    overrides: {lmpc: {controller: lmpc-triggered, plan_poses: reference},
                force_controller: {pose_feedback.enabled: true}}
  - name: lmpc-triggered-pfr-h0.1
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc: {controller: lmpc-triggered, plan_poses: reference, lmpc.prediction_horizon: 40,
             lmpc.control_horizon: 12, lmpc.dv_max: 0.1, lmpc.domega_max: 0.25,
             lmpc.laguerre_pole: 0.8944}
      force_controller: {pose_feedback.enabled: true}
  - name: lmpc-triggered-pfr-h0.05
    overrides:
      shared: {timing.outer_period: 0.05, timing.command_ramp: 0.025}
      lmpc: {controller: lmpc-triggered, plan_poses: reference, lmpc.prediction_horizon: 80,
             lmpc.control_horizon: 24, lmpc.dv_max: 0.05, lmpc.domega_max: 0.125,
             lmpc.laguerre_pole: 0.9457}
      force_controller: {pose_feedback.enabled: true}
  # pfr-h0.1 over an inner loop tolerant of the drives' lag (docs/dual-loop.md): the ESO
  # assumes a 25 ms torque lag and has 3x the velocity gain, the surface's fal a 10x wider
  # linear zone; kappa = 4 keeps the paper's scenario within 98 solves; an infeasible QP (a
  # corner the bounds cannot follow) is solved again with its bounds relaxed.
  - name: lmpc-triggered-pfr-h0.1-lag-tolerant
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc: {controller: lmpc-triggered, plan_poses: reference, lmpc.prediction_horizon: 40,
             lmpc.control_horizon: 12, lmpc.dv_max: 0.1, lmpc.domega_max: 0.25,
             lmpc.laguerre_pole: 0.8944, trigger.kappa: 4.0, lmpc.infeasible: relax}
      force_controller: {pose_feedback.enabled: true, eso.torque_lag: 0.025,
                         eso.linear.velocity_gain: 90.0, eso.angular.velocity_gain: 90.0,
                         aismc.delta: 0.1}
  # The lag-tolerant variant planning corners within its bounds (docs/dual-loop.md): the
  # Laguerre network spans the command's increments (the reference's steps enter as known
  # input, so a corner's plan is always feasible), the error model follows the reference's
  # heading over the horizon and weighs position 10x, and the pose feedback holds the robot
  # to the plan's predicted poses where the reference leaves the velocity bounds (pff).
  - name: lmpc-triggered-pff-h0.1-lag-tolerant
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc: {controller: lmpc-triggered, plan_poses: feasible, lmpc.prediction_horizon: 40,
             lmpc.control_horizon: 12, lmpc.dv_max: 0.1, lmpc.domega_max: 0.25,
             lmpc.laguerre_pole: 0.8944, trigger.kappa: 4.0, lmpc.infeasible: relax,
             lmpc.increments_of: command, lmpc.linearisation: along_horizon,
             lmpc.state_weights: [10.0, 10.0, 1.0]}
      force_controller: {pose_feedback.enabled: true, eso.torque_lag: 0.025,
                         eso.linear.velocity_gain: 90.0, eso.angular.velocity_gain: 90.0,
                         aismc.delta: 0.1}
  # Tuned by wmr-tune, every one by the same protocol (config/tuning/<name>.yaml,
  # docs/tuning.md): the entry's overrides with the best of its 20 trials.
  - name: kanayama-tuned
    overrides:
      shared: {timing.outer_period: 0.01, timing.command_ramp: 0.0}
      lmpc: {controller: kanayama, kanayama.k_x: 39.66, kanayama.k_y: 96.94,
        kanayama.k_theta: 62.52}
  - name: kanayama-pi-tuned
    overrides:
      shared: {timing.outer_period: 0.01, timing.command_ramp: 0.0}
      lmpc: {controller: kanayama, kanayama.k_x: 12.5, kanayama.k_y: 34.81,
        kanayama.k_theta: 2.818}
      force_controller: {inner: pi, pi.linear.proportional_gain: 53.22,
        pi.linear.integral_gain: 3024.0, pi.angular.proportional_gain: 89.52,
        pi.angular.integral_gain: 8160.0}
  - name: lmpc-triggered-tuned
    overrides:
      lmpc:
        controller: lmpc-triggered
        lmpc.state_weights: [5.753, 22.97, 5.556]
        lmpc.input_weight: 1.534
        lmpc.laguerre_pole: 0.3814
        lmpc.laguerre_terms: 8
        trigger.kappa: 3.328
      force_controller: {eso.linear.velocity_gain: 123.9, eso.linear.disturbance_gain: 6078.0,
        eso.angular.velocity_gain: 26.02, eso.angular.disturbance_gain: 544.5,
        aismc.linear.surface_gain: 1.328, aismc.angular.surface_gain: 7.729,
        aismc.adaptation_rate: 0.9252}
  - name: lmpc-triggered-pfr-h0.1-tuned
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc:
        controller: lmpc-triggered
        plan_poses: reference
        lmpc.prediction_horizon: 40
        lmpc.control_horizon: 12
        lmpc.dv_max: 0.1
        lmpc.domega_max: 0.25
        lmpc.laguerre_pole: 0.8944
        lmpc.state_weights: [150.3, 238.0, 6.96]
        trigger.kappa: 3.352
      force_controller: {pose_feedback.enabled: true, pose_feedback.k_x: 29.36,
        pose_feedback.k_y: 191.3, pose_feedback.k_theta: 22.86}
  - name: nmpc-tuned
    overrides:
      lmpc:
        controller: nmpc
        lmpc.state_weights: [900.2, 632.1, 2.658]
        lmpc.input_weight: 0.173
        lmpc.prediction_horizon: 18
  - name: lmpc-triggered-pff-h0.1-lag-tolerant-tuned
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc:
        controller: lmpc-triggered
        plan_poses: feasible
        lmpc.prediction_horizon: 40
        lmpc.control_horizon: 12
        lmpc.dv_max: 0.1
        lmpc.domega_max: 0.25
        lmpc.laguerre_pole: 0.8944
        trigger.kappa: 2.549
        lmpc.infeasible: relax
        lmpc.increments_of: command
        lmpc.linearisation: along_horizon
        lmpc.state_weights: [56.3, 0.8384, 0.6685]
      force_controller: {pose_feedback.enabled: true, eso.torque_lag: 0.025,
        eso.linear.velocity_gain: 286.5, eso.angular.velocity_gain: 50.61,
        aismc.delta: 0.1, pose_feedback.k_x: 20.38, pose_feedback.k_y: 64.92,
        pose_feedback.k_theta: 5.309}
families:
  - name: model-mismatch
    description: the true robot differs from the controllers' nominal model
    parameters:
      plant_sim:
        plant.model.mass: {relative_uniform: [0.7, 1.3]}
        plant.model.inertia: {relative_uniform: [0.7, 1.3]}
        plant.model.wheel_radius: {relative_uniform: [0.95, 1.05]}
        plant.model.half_track: {relative_uniform: [0.95, 1.05]}
  - name: disturbance
    description: a constant force bias and force noise on top of the paper's disturbance
    parameters:
      plant_sim:
        disturbance.bias: {enabled: true, force: {uniform: [[-5.0, -3.0], [5.0, 3.0]]}}
        disturbance.noise:
          enabled: true
          std: {uniform: [[0.0, 0.0], [4.0, 2.0]]}
          seed: {integers: [0, 2147483647]}
  - name: link-impairment
    description: delay, jitter, loss and an outage on the outer-to-inner link
    parameters:
      link:
        link.delay: {uniform: [0.0, 0.1]}
        link.jitter: {uniform: [0.0, 0.05]}
        link.loss: {uniform: [0.0, 0.3]}
        link.seed: {integers: [0, 2147483647]}
        link.outage: {choice: [[0.0, 0.0], [20.0, 20.5], [35.0, 36.0]]}
  - name: aggressive-references
    description: faster and tighter built-in references that bring v_r and omega_r close to
      the bounds (within them, so a controller can follow)
    parameters:
      shared:
        trajectory.name: {choice: [rose, circle, lemniscate]}
        # The rose's v_r peaks at 0.63 m/s times this factor: at most 0.79 m/s.
        trajectory.rose.angular_rate: {relative_uniform: [1.0, 1.25]}
        # omega_r = speed / radius: at most 0.94 rad/s.
        trajectory.circle: {radius: {uniform: [0.8, 2.0]}, speed: {uniform: [0.5, 0.75]}}
        # v_r peaks at size * 2 pi / period * sqrt(2): at most 0.74 m/s.
        trajectory.lemniscate: {size: {uniform: [1.5, 2.5]}, period: {uniform: [30.0, 45.0]}}
  - name: right-angle-road
    description: the right-angled road (the paper's Ref. 24), its corner inside 10-60 s
    parameters:
      shared:
        trajectory.name: right_angle
        trajectory.right_angle:
          leg_length: 10.0
          speed: {uniform: [0.4, 0.8]}
          corner_radius: {uniform: [0.2, 1.0]}
  - name: right-angle-road-bounded
    description: the right-angled road as above, every controller's tracked command held by
      the inner loop to the accelerations the LMPC's increment bounds allow (1 m/s^2,
      2.5 rad/s^2), as a robot's drives would
    parameters:
      shared:
        trajectory.name: right_angle
        trajectory.right_angle:
          leg_length: 10.0
          speed: {uniform: [0.4, 0.8]}
          corner_radius: {uniform: [0.2, 1.0]}
      force_controller:
        limits.acceleration: 1.0
        limits.angular_acceleration: 2.5
  - name: actuator-lag-friction
    description: a first-order torque lag and Coulomb and viscous friction at each wheel
    parameters:
      plant_sim:
        plant.torque_lag: {uniform: [0.0, 0.03]}
        plant.friction.coulomb: {uniform: [[0.0, 0.0], [0.5, 0.5]]}
        plant.friction.viscous: {uniform: [[0.0, 0.0], [0.05, 0.05]]}
  - name: actuator-lag-friction-modelled
    description: as actuator-lag-friction, the ESO assuming the lag's mid value (15 ms, as
      from a drive's data sheet; eso.torque_lag) while the true lag is 0-30 ms
    parameters:
      plant_sim:
        plant.torque_lag: {uniform: [0.0, 0.03]}
        plant.friction.coulomb: {uniform: [[0.0, 0.0], [0.5, 0.5]]}
        plant.friction.viscous: {uniform: [[0.0, 0.0], [0.05, 0.05]]}
      force_controller:
        eso.torque_lag: 0.015
  - name: odometry-noise-latency
    description: Gaussian noise on the odometry's pose and twist, and its latency
    parameters:
      plant_sim:
        odometry.pose_std: {uniform: [[0.0, 0.0, 0.0], [0.005, 0.005, 0.005]]}
        odometry.twist_std: {uniform: [[0.0, 0.0], [0.02, 0.02]]}
        odometry.seed: {integers: [0, 2147483647]}
        odometry.latency: {choice: [0.0, 0.01, 0.02, 0.03]}
  - name: wheel-slip
    description: longitudinal slip at each wheel (the ground speed is 1 - s of the rim's)
    parameters:
      plant_sim:
        plant.slip: {uniform: [[0.0, 0.0], [0.1, 0.1]]}
  - name: payload-slope
    description: a payload put on between 15 and 45 s, and a constant slope force
    parameters:
      plant_sim:
        plant.payload.time: {uniform: [15.0, 45.0]}
        plant.payload.mass: {uniform: [0.0, 4.0]}
        plant.payload.inertia: {uniform: [0.0, 2.0]}
        plant.slope.force: {uniform: [0.0, 15.0]}
        plant.slope.direction: {uniform: [-3.14159, 3.14159]}
