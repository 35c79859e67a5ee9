# The paper's own setting (Section 4): the reduced model of Eq. 11 in the paper's units, run
# with the paper's h and gains (controller preset 'paper').  Keys as in default.yaml, plus
#   model    'reduced': the plant is Eq. 11, x3' = f(t) u + gamma(t), y = x2
#   preset   the controller preset the scenario is meant for (run_scenario and compare use it)
#   reduced  how the rock load sets f(t) and gamma(t) (roofbolter_plant.reduced.ReducedParams):
#              f(t)     = gain * beta(t) * sqrt(1 - T(t) / stall_torque)
#              gamma(t) = disturbance_offset - disturbance_per_torque * T(t)
#            T(t) = smoothed load torque + torque disturbance (N m), beta(t) = drift.beta
#
# What Section 4 gives, and what it does not (the text of the paper has no numbers for
# Figs. 5 and 6, so every level below is an assumption, stated where it is made):
# * x_d is "set according to the characteristics of the surrounding rock" (Table 1) as steps,
#   smoothed by the transition process (Fig. 5): one setpoint per stratum, drilled from the
#   coal upward, the same strata, timing and rule as default.yaml, scaled to 5 in coal;
# * "some elements ... such as T_t may change suddenly and form a sudden disturbance" and the
#   total disturbance x4 is Fig. 6: gamma follows the load torque of each stratum (its
#   T_t + Delta_r term in Eq. 11), with the jam and the void of default.yaml as the sudden
#   changes; the state terms of gamma (x1, x2, x3) are left out (gamma is a signal of time);
# * f(t) is uncertain "since beta, C_tm and k_v are time-varying" (Section 2) and goes with
#   sqrt(P_s - P_L): it falls with the load and with the bulk-modulus drift;
# * h = 0.002 s and all gains are the preset 'paper' (the controllers assume f_nominal = 1);
# * the duration is not given: 20 s like default.yaml (if |e| were uniform, ITAE = MEAE T^2/2
#   would give T = 6.1-8.0 s from the rows of Tables 2 and 4, so our ITAE and ITACI are larger
#   for the same error and input);
# * measurement noise: none in the paper (noise_std 0; a parameter, e.g. plant_node
#   -p noise_std:=0.005 or Scenario.replace(noise_std=...)).
#
# Levels that result (steady values at beta = 1; `python -c "from roofbolter_plant.scenario
# import Scenario; print(Scenario.load('paper').describe())"`):
#   stratum            from - to (s)   T (N m)   f      gamma    -gamma/f (u that holds it)
#   coal                0.000 -  2.893   60.3    1.102  -2.003   1.82
#   sandy mudstone      2.893 -  9.008   77.0    1.074  -2.558   2.38
#   medium sandstone    9.008 - 10.145  146.0    0.947  -4.846   5.12
#   fine sandstone     10.145 - 12.417  215.4    0.799  -7.152   8.96
#   sandy mudstone     12.417 - 20.000   96.6    1.039  -3.208   3.09
#   jam (9.4-9.7 s, +90 N m): f 0.749 (0.713 with the drift), gamma -7.84;
#   void (16.0-16.4 s, -70 N m): gamma -0.88.
# With the drift and the torque fluctuation the true f is 0.70-1.11 against the controllers'
# f_nominal = 1 (an uncertain gain of -30 % to +11 %); the largest input that holds the speed
# (11.1 at the jam) is of the order of the paper's MAACI (7.3-10.3).

name: paper
description: >-
  The paper's setting: reduced model Eq. 11 in paper units, preset paper (h = 2 ms, Section 4
  gains), Table 1 strata with one setpoint per stratum (5.0 in coal down to 3.8 in fine
  sandstone), gamma and f from the rock load with a jam and a void, no noise.
model: reduced
preset: paper

period: 0.002
duration: 20.0
seed: 42
noise_std: 0.0            # rad/s (paper units); the paper's simulation has none
feed_rate: 0.484          # m/s: 9.68 m of strata in 20 s, as default.yaml

reduced:
  # f at no load (paper units, (rad/s^3)/A): 1.2 = the 20 % gain error of the earlier
  # reduced set-up (roofbolter_study.deviations.run_reduced), at no load
  gain: 1.2
  # N m: D_m P_s of config/hydraulics.yaml (180 cm^3/rev, 13.5 MPa), where P_L = P_s and
  # the valve can pass no more flow: f = gain sqrt(1 - T / stall_torque)
  stall_torque: 386.7
  # (rad/s^3)/(N m): coal's 60.3 N m gives gamma = -2.0, the earlier set-up's first level
  disturbance_per_torque: 0.0332
  disturbance_offset: 0.0 # rad/s^3
  f_nominal: 1.0          # (rad/s^3)/A, what the controllers assume (preset paper)
  i_max: 20.0             # A (paper units): the paper preset's output limit +-20
  speed_max: 100.0        # rad/s (paper units): largest setpoint
  substeps: 1             # RK4 sub-steps per control step

# The rock load (N m) as in default.yaml: T = 15 + 10 f + 0.7 per MPa, 20 ms lag
load_model:
  base_torque: 15.0            # N m
  strength_coefficient: 10.0   # N m per unit of Protodyakonov f
  pressure_coefficient: 7.0e-7 # N m per Pa
  time_constant: 0.02          # s

initial: {angle: 0.0, speed: 0.0, acceleration: 0.0}   # rad, rad/s, rad/s^2: at rest

# Table 1 from the coal upward (thickness column; see default.yaml for its inconsistent
# cumulative column).  Setpoints: default.yaml's rule 67.0 - (f - 3) 16/9 rad/s scaled by
# 5/67 (paper units): harder rock turns slower.
strata:
  - {name: coal, thickness: 1.40, pressure: 21.9e6, strength: 3.0, setpoint: 5.000}
  - {name: sandy mudstone, thickness: 2.96, pressure: 31.5e6, strength: 4.0, setpoint: 4.867}
  - {name: medium sandstone, thickness: 0.55, pressure: 72.8e6, strength: 8.0, setpoint: 4.337}
  - {name: fine sandstone, thickness: 1.10, pressure: 114.9e6, strength: 12.0, setpoint: 3.806}
  - {name: sandy mudstone, thickness: 3.67, pressure: 45.2e6, strength: 5.0, setpoint: 4.735}

# The sudden disturbances (Fig. 6), as default.yaml: a jam and a void
events:
  - {name: jam, start: 9.4, duration: 0.3, torque: 90.0}
  - {name: void, start: 16.0, duration: 0.4, torque: -70.0}

disturbances:
  # Delta_r (N m), the bit-rock torque fluctuation of default.yaml: gamma +-0.23
  torque:
    type: sum
    terms:
      - {type: sine, amplitude: 5.0, frequency: 2.5}
      - {type: sine, amplitude: 2.0, frequency: 7.0, phase: 1.0}

drift:
  # f falls 10 % over the run with the bulk modulus (oil warming), as default.yaml
  beta: {type: ramp, start: 0.0, slope: -0.005, initial: 1.0}
