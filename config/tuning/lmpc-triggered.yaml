# The comparison's tuning protocol, the same for every controller (docs/tuning.md): four
# robustness families, training seeds 1000-1001 (30 s runs), held-out seeds 0-4 of the
# robustness campaign (60 s), 20 trials of the TPE sampler from the defaults; J: the geometric
# mean of the families' median RMS position errors, plus 10 mm per failed run and 1 mm per run
# at the torque limit.
#   wmr-tune --spec config/tuning/lmpc-triggered.yaml --workers 2 --out results/tuning-lmpc-triggered
controller: lmpc-triggered
campaign: ../campaigns/robustness.yaml
families: [model-mismatch, disturbance, aggressive-references, right-angle-road]
training: {first_seed: 1000, runs: 2, duration: 30.0}
held_out: {first_seed: 0, runs: 5, duration: 60.0}
trials: 20
sampler_seed: 0
objective: {metric: rms_position_error_m, statistic: median, across_families: geometric_mean,
            failed_run_penalty: 0.01, torque_bound_penalty: 0.001}
# The paper's LMPC-AISMC (triggered LMPC at 5 Hz over the ESO-AISMC): the QP's weights, the
# Laguerre pole and number of terms, the trigger's kappa, the ESO's and the AISMC's gains.
parameters:
  lmpc:
    lmpc.state_weights: [{low: 0.1, high: 1000.0, log: true},
                         {low: 0.1, high: 1000.0, log: true},
                         {low: 0.1, high: 1000.0, log: true}]
    lmpc.input_weight: {low: 0.001, high: 10.0, log: true}
    lmpc.laguerre_pole: {low: 0.3, high: 0.95}
    lmpc.laguerre_terms: {low: 2, high: 12, integer: true}
    trigger.kappa: {low: 0.25, high: 8.0, log: true}
  force_controller:
    eso.linear.velocity_gain: {low: 5.0, high: 300.0, log: true}
    eso.linear.disturbance_gain: {low: 20.0, high: 20000.0, log: true}
    eso.angular.velocity_gain: {low: 5.0, high: 300.0, log: true}
    eso.angular.disturbance_gain: {low: 20.0, high: 20000.0, log: true}
    aismc.linear.surface_gain: {low: 0.5, high: 50.0, log: true}
    aismc.angular.surface_gain: {low: 0.5, high: 50.0, log: true}
    aismc.adaptation_rate: {low: 0.001, high: 1.0, log: true}
