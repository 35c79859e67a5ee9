# Smoke study: 2 controllers x 4 runs on the 2 s step scenario (seconds; the tests use it).
#   study studies/smoke.yaml --out /tmp/smoke
# Keys: see src/roofbolter_study/roofbolter_study/spec.py.  Plant values are multipliers on the
# nominal plant (1.0 = nominal); the controllers are designed on the nominal plant.
name: smoke
description: SMC-INESO and PD-ILESO on the step scenario, sampled plant, delay and noise.
seed: 20261215
runs: 4
controllers: [smc_ineso, pd_ileso]
scenarios: [step]
plant:
  inertia: {dist: log-uniform, low: 0.7, high: 1.4}
  bulk_modulus: {dist: uniform, low: 0.8, high: 1.2}
  rock_torque: {dist: normal, mean: 1.0, std: 0.1, low: 0.7, high: 1.3}
  dead_zone: {dist: choice, values: [1.0, 1.25]}
delay_steps: {dist: choice, values: [0, 1]}
noise_std: {dist: uniform, low: 0.0, high: 0.05}   # rad/s
