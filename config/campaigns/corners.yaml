# What each change of lmpc-triggered-pff-h0.1-lag-tolerant does on the right-angled roads
# (docs/dual-loop.md): the lag-tolerant variant, then one change after another, and the
# NMPC; the two road families as config/campaigns/robustness.yaml has them.
#   wmr-campaign --spec config/campaigns/corners.yaml --out results/campaign-corners
# Format: docs/campaigns.md.
parameter_file: ../paper.yaml
duration: 60.0
runs_per_cell: 20
failure:
  bounds: {max_position_error_after_10s_m: 0.5}
controllers:
  - name: nmpc
    overrides: {lmpc: {controller: nmpc}}
  # the lag-tolerant variant as it is (the paper's increments, the reference's poses)
  - name: pfr-h0.1-lag-tolerant
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc: {controller: lmpc-triggered, lmpc.prediction_horizon: 40, lmpc.control_horizon: 12,
             lmpc.dv_max: 0.1, lmpc.domega_max: 0.25, lmpc.laguerre_pole: 0.8944,
             trigger.kappa: 4.0, lmpc.infeasible: relax,
             plan_poses: reference}
      force_controller: {pose_feedback.enabled: true, eso.torque_lag: 0.025,
                         eso.linear.velocity_gain: 90.0, eso.angular.velocity_gain: 90.0,
                         aismc.delta: 0.1}
  # the command's increments
  - name: command
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc: {controller: lmpc-triggered, lmpc.prediction_horizon: 40, lmpc.control_horizon: 12,
             lmpc.dv_max: 0.1, lmpc.domega_max: 0.25, lmpc.laguerre_pole: 0.8944,
             trigger.kappa: 4.0, lmpc.infeasible: relax,
             plan_poses: reference, lmpc.increments_of: command}
      force_controller: {pose_feedback.enabled: true, eso.torque_lag: 0.025,
                         eso.linear.velocity_gain: 90.0, eso.angular.velocity_gain: 90.0,
                         aismc.delta: 0.1}
  # and the plan's predicted poses throughout
  - name: command-predicted
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc: {controller: lmpc-triggered, lmpc.prediction_horizon: 40, lmpc.control_horizon: 12,
             lmpc.dv_max: 0.1, lmpc.domega_max: 0.25, lmpc.laguerre_pole: 0.8944,
             trigger.kappa: 4.0, lmpc.infeasible: relax,
             plan_poses: predicted, lmpc.increments_of: command}
      force_controller: {pose_feedback.enabled: true, eso.torque_lag: 0.025,
                         eso.linear.velocity_gain: 90.0, eso.angular.velocity_gain: 90.0,
                         aismc.delta: 0.1}
  # and the predicted poses where the reference leaves the bounds
  - name: command-feasible
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc: {controller: lmpc-triggered, lmpc.prediction_horizon: 40, lmpc.control_horizon: 12,
             lmpc.dv_max: 0.1, lmpc.domega_max: 0.25, lmpc.laguerre_pole: 0.8944,
             trigger.kappa: 4.0, lmpc.infeasible: relax,
             plan_poses: feasible, lmpc.increments_of: command}
      force_controller: {pose_feedback.enabled: true, eso.torque_lag: 0.025,
                         eso.linear.velocity_gain: 90.0, eso.angular.velocity_gain: 90.0,
                         aismc.delta: 0.1}
  # the reference's poses, with position weighed 10x and the model along the horizon
  - name: command-weights-along
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc: {controller: lmpc-triggered, lmpc.prediction_horizon: 40, lmpc.control_horizon: 12,
             lmpc.dv_max: 0.1, lmpc.domega_max: 0.25, lmpc.laguerre_pole: 0.8944,
             trigger.kappa: 4.0, lmpc.infeasible: relax,
             plan_poses: reference, lmpc.increments_of: command,
             lmpc.state_weights: [10.0, 10.0, 1.0], lmpc.linearisation: along_horizon}
      force_controller: {pose_feedback.enabled: true, eso.torque_lag: 0.025,
                         eso.linear.velocity_gain: 90.0, eso.angular.velocity_gain: 90.0,
                         aismc.delta: 0.1}
  # feasible poses and position weighed 10x, the model frozen
  - name: command-feasible-weights
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc: {controller: lmpc-triggered, lmpc.prediction_horizon: 40, lmpc.control_horizon: 12,
             lmpc.dv_max: 0.1, lmpc.domega_max: 0.25, lmpc.laguerre_pole: 0.8944,
             trigger.kappa: 4.0, lmpc.infeasible: relax,
             plan_poses: feasible, lmpc.increments_of: command,
             lmpc.state_weights: [10.0, 10.0, 1.0]}
      force_controller: {pose_feedback.enabled: true, eso.torque_lag: 0.025,
                         eso.linear.velocity_gain: 90.0, eso.angular.velocity_gain: 90.0,
                         aismc.delta: 0.1}
  # all four: lmpc-triggered-pff-h0.1-lag-tolerant of robustness.yaml
  - name: pff-h0.1-lag-tolerant
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc: {controller: lmpc-triggered, lmpc.prediction_horizon: 40, lmpc.control_horizon: 12,
             lmpc.dv_max: 0.1, lmpc.domega_max: 0.25, lmpc.laguerre_pole: 0.8944,
             trigger.kappa: 4.0, lmpc.infeasible: relax,
             plan_poses: feasible, lmpc.increments_of: command,
             lmpc.state_weights: [10.0, 10.0, 1.0], lmpc.linearisation: along_horizon}
      force_controller: {pose_feedback.enabled: true, eso.torque_lag: 0.025,
                         eso.linear.velocity_gain: 90.0, eso.angular.velocity_gain: 90.0,
                         aismc.delta: 0.1}
families:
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
