# The comparison's tuning protocol, the same for every controller (docs/tuning.md): four
# robustness families, training seeds 1000-1001 (30 s runs), held-out seeds 0-4 of the
# robustness campaign (60 s), 20 trials of the TPE sampler from the defaults; J: the geometric
# mean of the families' median RMS position errors, plus 10 mm per failed run and 1 mm per run
# at the torque limit.
#   wmr-tune --spec config/tuning/lmpc-triggered-pfr-h0.1.yaml --workers 2 --out results/tuning-lmpc-triggered-pfr-h0.1
controller: lmpc-triggered-pfr-h0.1
campaign: ../campaigns/robustness.yaml
families: [model-mismatch, disturbance, aggressive-references, right-angle-road]
training: {first_seed: 1000, runs: 2, duration: 30.0}
held_out: {first_seed: 0, runs: 5, duration: 60.0}
trials: 20
sampler_seed: 0
objective: {metric: rms_position_error_m, statistic: median, across_families: geometric_mean,
            failed_run_penalty: 0.01, torque_bound_penalty: 0.001}
# The dual loop's variant pfr-h0.1 (10 Hz, the plan's reference poses held by the on-board
# pose feedback): the pose feedback's gains, the QP's weights and the trigger's kappa.
parameters:
  lmpc:
    lmpc.state_weights: [{low: 0.1, high: 1000.0, log: true},
                         {low: 0.1, high: 1000.0, log: true},
                         {low: 0.1, high: 1000.0, log: true}]
    trigger.kappa: {low: 0.25, high: 8.0, log: true}
  force_controller:
    pose_feedback.k_x: {low: 1.0, high: 100.0, log: true}
    pose_feedback.k_y: {low: 4.0, high: 4000.0, log: true}
    pose_feedback.k_theta: {low: 1.0, high: 200.0, log: true}
