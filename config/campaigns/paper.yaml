# The paper's scenario (config/paper.yaml: the rose, the sine-cosine disturbance and the pulse
# at 30 s) under every outer-loop controller, 60 s each. The scenario has no random part, so
# one seed per cell: the table compares the controllers on the paper's own experiment.
#   wmr-campaign --spec config/campaigns/paper.yaml --out results/campaign-paper
# Format: docs/campaigns.md.
parameter_file: ../paper.yaml
duration: 60.0
runs_per_cell: 1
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
  # Stiffer gains than Kanayama's classic (10, 64, 16), the same (40, 400, 40) for the
  # baseline and for the variants' pose feedback (docs/dual-loop.md: the comparison at the
  # defaults, and at these).
  - name: kanayama-stiff
    overrides: {shared: {timing.outer_period: 0.01, timing.command_ramp: 0.0},
                lmpc: {controller: kanayama, kanayama.k_x: 40.0, kanayama.k_y: 400.0,
                       kanayama.k_theta: 40.0}}
  - name: lmpc-triggered-pf-h0.05-stiff
    overrides:
      shared: {timing.outer_period: 0.05, timing.command_ramp: 0.025}
      lmpc: {controller: lmpc-triggered, lmpc.prediction_horizon: 80,
             lmpc.control_horizon: 24, lmpc.dv_max: 0.05, lmpc.domega_max: 0.125,
             lmpc.laguerre_pole: 0.9457}
      force_controller: {pose_feedback.enabled: true, pose_feedback.k_x: 40.0,
                         pose_feedback.k_y: 400.0, pose_feedback.k_theta: 40.0}
  - name: lmpc-triggered-pfr-h0.1-stiff
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc: {controller: lmpc-triggered, plan_poses: reference, lmpc.prediction_horizon: 40,
             lmpc.control_horizon: 12, lmpc.dv_max: 0.1, lmpc.domega_max: 0.25,
             lmpc.laguerre_pole: 0.8944}
      force_controller: {pose_feedback.enabled: true, pose_feedback.k_x: 40.0,
                         pose_feedback.k_y: 400.0, pose_feedback.k_theta: 40.0}
  - name: lmpc-triggered-pfr-h0.05-stiff
    overrides:
      shared: {timing.outer_period: 0.05, timing.command_ramp: 0.025}
      lmpc: {controller: lmpc-triggered, plan_poses: reference, lmpc.prediction_horizon: 80,
             lmpc.control_horizon: 24, lmpc.dv_max: 0.05, lmpc.domega_max: 0.125,
             lmpc.laguerre_pole: 0.9457}
      force_controller: {pose_feedback.enabled: true, pose_feedback.k_x: 40.0,
                         pose_feedback.k_y: 400.0, pose_feedback.k_theta: 40.0}
  - name: lmpc-triggered-pfr-h0.1-lag-tolerant-stiff
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc: {controller: lmpc-triggered, plan_poses: reference, lmpc.prediction_horizon: 40,
             lmpc.control_horizon: 12, lmpc.dv_max: 0.1, lmpc.domega_max: 0.25,
             lmpc.laguerre_pole: 0.8944, trigger.kappa: 4.0, lmpc.infeasible: relax}
      force_controller: {pose_feedback.enabled: true, eso.torque_lag: 0.025,
                         eso.linear.velocity_gain: 90.0, eso.angular.velocity_gain: 90.0,
                         aismc.delta: 0.1, pose_feedback.k_x: 40.0, pose_feedback.k_y: 400.0,
                         pose_feedback.k_theta: 40.0}
  - name: lmpc-triggered-pff-h0.1-lag-tolerant-stiff
    overrides:
      shared: {timing.outer_period: 0.1, timing.command_ramp: 0.05}
      lmpc: {controller: lmpc-triggered, plan_poses: feasible, lmpc.prediction_horizon: 40,
             lmpc.control_horizon: 12, lmpc.dv_max: 0.1, lmpc.domega_max: 0.25,
             lmpc.laguerre_pole: 0.8944, trigger.kappa: 4.0, lmpc.infeasible: relax,
             lmpc.increments_of: command, lmpc.linearisation: along_horizon,
             lmpc.state_weights: [10.0, 10.0, 1.0]}
      force_controller: {pose_feedback.enabled: true, eso.torque_lag: 0.025,
                         eso.linear.velocity_gain: 90.0, eso.angular.velocity_gain: 90.0,
                         aismc.delta: 0.1, pose_feedback.k_x: 40.0, pose_feedback.k_y: 400.0,
                         pose_feedback.k_theta: 40.0}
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
  - name: paper
    description: the paper's numerical experiment as config/paper.yaml has it
