# Default study (scripts/study.sh): the nine controllers, the 20 s default scenario, 200 runs
# each on sampled plants; every controller designed on the nominal plant (hydraulic preset).
#   study studies/default.yaml --out study-default && study_report study-default
# Keys: see src/roofbolter_study/roofbolter_study/spec.py.  Plant values are multipliers on
# the nominal plant (1.0 = nominal).  Ranges: the +-20 % on beta and k_v that f_min/f_max of
# config/hydraulics.yaml are sized for, inertia from half to double (drill steel length,
# chuck), rock torque +-30 % (strata vary), supply pressure and pump flow -15 % .. +5 % (a
# worn pump, a relief set low), dead zone +-25 % (spool wear).  Noise: 0 .. 0.1 rad/s (the
# scenario's 0.05 in the middle).  No extra input delay: one 2 ms step moves most controllers
# into a limit cycle (issue 9), which would dominate every distribution; `margins` measures
# it per controller.  A study with delay: delay_steps: {dist: choice, values: [0, 1]}; or the
# plant's own continuous delay and valve lag (s, issue 15): input_delay: {dist: uniform,
# low: 0.0, high: 0.001}, valve_time_constant: {dist: choice, values: [0.0, 0.004]}.
name: default
description: Nine controllers, default scenario, 200 sampled plants each.
seed: 9
runs: 200
controllers: all
scenarios: [default]
plant:
  inertia: {dist: log-uniform, low: 0.5, high: 2.0}
  bulk_modulus: {dist: uniform, low: 0.8, high: 1.2}
  rock_torque: {dist: normal, mean: 1.0, std: 0.15, low: 0.7, high: 1.3}
  supply_pressure: {dist: uniform, low: 0.85, high: 1.05}
  pump_flow: {dist: uniform, low: 0.85, high: 1.05}
  dead_zone: {dist: uniform, low: 0.75, high: 1.25}
  valve_gain: {dist: uniform, low: 0.8, high: 1.2}
delay_steps: 0
noise_std: {dist: uniform, low: 0.0, high: 0.1}    # rad/s
