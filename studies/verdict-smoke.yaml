# Smoke verdict campaign: all nine controllers, two scenarios, five conditions, 20 held-out
# runs a cell (the tuned condition tunes on 2 other runs with 6 candidates each: a smoke
# budget, not a tuning; the actuator conditions delay and valve-lag run on step only: the
# reduced model of paper has no valve).
#   verdict studies/verdict-smoke.yaml --out /tmp/verdict-smoke
# Keys: a study spec (src/roofbolter_study/roofbolter_study/spec.py) plus conditions and
# failure_meae (src/roofbolter_study/roofbolter_study/campaign.py).
name: verdict-smoke
description: Nine controllers on step and paper, untuned, tuned, paper-normalised, delay, valve lag.
seed: 20261221
runs: 20
controllers: all
scenarios:
  - step
  - {name: paper, preset: paper, plant: {}}   # the reduced model: no plant to sample
plant:
  inertia: {dist: log-uniform, low: 0.7, high: 1.4}
  rock_torque: {dist: normal, mean: 1.0, std: 0.1, low: 0.7, high: 1.3}
noise_std: {dist: uniform, low: 0.0, high: 0.05}   # rad/s
failure_meae: 5.0                                  # rad/s
conditions:
  untuned: {}
  tuned: {evaluations: 6, train: 2}
  paper-normalisation: {}
  delay: {delay_max: 0.002}                 # s: input delay uniform in [0, 2 ms]
  valve-lag: {lag_low: 0.002, lag_high: 0.008}   # s: spool time constant uniform
