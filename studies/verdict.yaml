# The verdict campaign: all nine controllers on the packaged scenarios where a Monte Carlo
# campaign makes sense (default, step; paper with its preset; realistic is 484 s a run and is
# left out), untuned, tuned with an equal budget, and with the paper's INESO normalisation;
# 200 held-out runs a cell; with real actuators (input delay up to 2 ms, spool time constant
# 2-8 ms), untuned and tuned for them (robust-tuned; not on paper: the reduced model has no
# valve).
#   scripts/verdict.sh                     -> runs/verdict/ (runs.csv, verdict.json, verdict.md)
name: verdict
description: Nine controllers, default/step/paper, untuned, tuned, paper-normalised, real actuators.
seed: 9
runs: 200
controllers: all
scenarios:
  - default
  - step
  - {name: paper, preset: paper, plant: {}}   # the reduced model: no plant to sample
plant:
  inertia: {dist: log-uniform, low: 0.5, high: 2.0}
  bulk_modulus: {dist: uniform, low: 0.8, high: 1.2}
  rock_torque: {dist: normal, mean: 1.0, std: 0.15, low: 0.7, high: 1.3}
  supply_pressure: {dist: uniform, low: 0.85, high: 1.05}
  pump_flow: {dist: uniform, low: 0.85, high: 1.05}
  dead_zone: {dist: uniform, low: 0.75, high: 1.25}
  valve_gain: {dist: uniform, low: 0.8, high: 1.2}
noise_std: {dist: uniform, low: 0.0, high: 0.1}    # rad/s
failure_meae: 5.0                                  # rad/s
conditions:
  untuned: {}
  tuned: {evaluations: 60, train: 4}
  paper-normalisation: {}
  delay: {delay_max: 0.002}                       # s: input delay uniform in [0, 2 ms]
  valve-lag: {lag_low: 0.002, lag_high: 0.008}    # s: spool time constant uniform
  robust-tuned: {evaluations: 60, train: 4, delay_max: 0.002, lag_low: 0.002, lag_high: 0.008}
