# The MuJoCo service_base (79 kg, config/robots/service_base.xml) under the conditions its contact model
# has and the ODE plant does not: floor friction, a payload's mass and where it sits, caster
# friction. 20 s runs (the metrics window is 10-20 s), 3 seeds a cell: run small on a shared
# machine. `wmr-campaign --spec config/campaigns/mujoco_service_base.yaml --workers 2
# --out results/campaign-mujoco-service_base`; results in docs/campaigns.md.
parameter_file: ../robots/service_base.yaml
duration: 20.0
runs_per_cell: 3
controllers:
  - name: lmpc-triggered
    overrides: {lmpc: {controller: lmpc-triggered}}
  - name: lmpc
    overrides: {lmpc: {controller: lmpc}}
  - name: mpc
    overrides: {lmpc: {controller: mpc}}
families:
  - name: nominal
    description: the params file's scenario, deterministic
    runs_per_cell: 1
  - name: floor-friction
    description: the floor's sliding friction drawn (the file's tyres and casters kept)
    parameters:
      plant_sim:
        plant.mujoco.floor_friction: {uniform: [0.4, 1.0]}
  - name: payload
    description: a payload fixed to the base, its mass and place drawn, unknown to the model
    parameters:
      plant_sim:
        plant.mujoco.payload_mass: {uniform: [0.0, 30.0]}
        plant.mujoco.payload_position: {uniform: [[-0.2, -0.15, 0.05], [0.2, 0.15, 0.3]]}
  - name: caster-friction
    description: the casters' sliding friction drawn (their own, over the floor's)
    parameters:
      plant_sim:
        plant.mujoco.caster_friction: {uniform: [0.05, 1.0]}
