# The comparison's tuning protocol, the same for every controller (docs/tuning.md): four
# robustness families, training seeds 1000-1001 (30 s runs), held-out seeds 0-4 of the
# robustness campaign (60 s), 20 trials of the TPE sampler from the defaults; J: the geometric
# mean of the families' median RMS position errors, plus 10 mm per failed run and 1 mm per run
# at the torque limit.
#   wmr-tune --spec config/tuning/nmpc.yaml --workers 2 --out results/tuning-nmpc
controller: nmpc
campaign: ../campaigns/robustness.yaml
families: [model-mismatch, disturbance, aggressive-references, right-angle-road]
training: {first_seed: 1000, runs: 2, duration: 30.0}
held_out: {first_seed: 0, runs: 5, duration: 60.0}
trials: 20
sampler_seed: 0
objective: {metric: rms_position_error_m, statistic: median, across_families: geometric_mean,
            failed_run_penalty: 0.01, torque_bound_penalty: 0.001}
# The nonlinear MPC at 5 Hz over the ESO-AISMC: its weights (by default the LMPC's) and its
# prediction horizon.
parameters:
  lmpc:
    lmpc.state_weights: [{low: 0.1, high: 1000.0, log: true},
                         {low: 0.1, high: 1000.0, log: true},
                         {low: 0.1, high: 1000.0, log: true}]
    lmpc.input_weight: {low: 0.001, high: 10.0, log: true}
    lmpc.prediction_horizon: {low: 8, high: 30, integer: true}
