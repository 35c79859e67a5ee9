# Default drilling scenario: the roof of Table 1 (Jincheng Sihe coal mine, paper Section 4)
# drilled in compressed time, ~20 s, with a jam and a void like the sudden disturbances of
# Fig. 6.  All values SI.  Loaded by roofbolter_plant.scenario.Scenario (unknown or missing
# keys, wrong types and out-of-range values are errors naming the field).
#
# Keys (required unless marked optional):
#   name, description                 optional text
#   period            control period h (s); the paper uses 0.002
#   duration          length of the run (s), a whole number of periods
#   seed              seed of numpy.random.default_rng for the measurement noise (int >= 0)
#   noise_std         std of the Gaussian noise on the measured speed (rad/s)
#   feed_rate         bit advance (m/s); a stratum may give its own feed_rate
#   hydraulics        optional: parameter file, by path (relative to this file first) or by
#                     name in the package's config/ (default config/hydraulics.yaml)
#   hydraulics_overrides  optional: mapping of HydraulicParams fields replacing the file's
#                     (e.g. valve_time_constant, s: the spool's first-order lag)
#   input_delay       optional: input delay of the valve (s, >= 0, at most 10, any value,
#                     not only whole periods): the plant applies at t the command given at
#                     t - input_delay (0 A before the first); default 0 = none.  Hydraulic
#                     model only.
#   load_model        T = base_torque + strength_coefficient * strength
#                         + pressure_coefficient * pressure  (N m), smoothed by a first-order
#                     lag with time_constant (s)
#   initial           optional: angle (rad), speed (rad/s), load_pressure (Pa or
#                     'equilibrium'), load_torque (N m; default: no initial transient)
#   strata            list, drilled in order from the roadway roof upward: name,
#                     thickness (m), pressure (Pa), strength (Protodyakonov f),
#                     setpoint (rad/s), optional feed_rate (m/s)
#   events            optional list: name, start (s), duration (s), torque (N m added to the
#                     load target), flow (m^3/s added to the flow disturbance)
#   setpoint_schedule optional list of {time (s), setpoint (rad/s)} replacing the strata's
#                     setpoints; the first at time 0
#   disturbances      optional: flow q(t) (m^3/s) and torque Delta_r(t) (N m) profiles
#   drift             optional: beta, profile of the bulk-modulus multiplier (1 = nominal)
# Profiles: a number, or {type: constant|step|sine|ramp|pulse|sum, ...}, see
# roofbolter_plant.reduced.make_profile.

name: default
description: >-
  Table 1 strata from the coal seam upward in compressed time (0.484 m/s feed, 20 s; the
  paper's simulation compresses time too), jam in the medium sandstone, void in the upper
  sandy mudstone, speed noise, slow bulk-modulus drift.

period: 0.002
duration: 20.0
seed: 42
# Speed sensor noise (rad/s): 0.05 rad/s = 0.5 rpm, an encoder-derived speed at 500 Hz
# (assumed; the paper gives no number).
noise_std: 0.05
# Compressed feed (m/s): 9.68 m of strata in 20 s.  Real roof drilling advances ~1 m/min,
# see realistic.yaml.
feed_rate: 0.484

# Load torque model (documented in roofbolter_plant/scenario.py):
#   T = 15 N m + 10 N m * f + 0.7 N m/MPa * pressure
# T_0 = 15 N m: the drill steel turning in the hole (flushing, wall friction).
# Calibrated so coal (f 3, 21.9 MPa) needs 60 N m -> p_L 2.5 MPa (18 % of P_s) and the
# hardest rock, fine sandstone (f 12, 114.9 MPa), 215 N m -> p_L 7.8 MPa (58 % of P_s,
# below the 85 % limit) at its setpoint; the motor stalls at D_m P_s = 387 N m.
# tau = 20 ms: a "sudden" change of the rock reaches 63 % in 10 control periods.
load_model:
  base_torque: 15.0            # N m
  strength_coefficient: 10.0   # N m per unit of Protodyakonov f
  pressure_coefficient: 7.0e-7 # N m per Pa (0.7 N m per MPa)
  time_constant: 0.02          # s

initial:
  angle: 0.0          # rad
  speed: 0.0          # rad/s, drill at rest against the coal
  load_pressure: 0.0  # Pa

# Table 1 in drilling order (coal at the roadway roof first).  Thickness from the table's
# Thickness column; its Cumulative column is inconsistent (4.91 + 1.10 = 6.01, not 6.33),
# so the total is 9.68 m, not 10.00 m.  Setpoint per stratum: harder rock turns slower,
# x_d = 67.0 - (f - 3) * 16/9 rad/s, i.e. 640 rpm in coal down to 487 rpm in fine
# sandstone, within the 485-645 rpm of roofbolters while drilling.
#   stratum            from - to (s)     T (N m)  p_L (MPa)  x_d (rad/s)  rpm  i (A)*
#   coal                0.000 -  2.893     60.3      2.46        67.0       640  0.745
#   sandy mudstone      2.893 -  9.008     77.1      3.03        65.2       623  0.746
#   medium sandstone    9.008 - 10.145    146.0      5.40        58.1       555  0.761
#   fine sandstone     10.145 - 12.417    215.4      7.79        51.0       487  0.798
#   sandy mudstone     12.417 - 20.000     96.6      3.71        63.4       605  0.751
#   * steady current that holds the setpoint (hydraulics.steady_state), for orientation.
strata:
  - {name: coal, thickness: 1.40, pressure: 21.9e6, strength: 3.0, setpoint: 67.0}
  - {name: sandy mudstone, thickness: 2.96, pressure: 31.5e6, strength: 4.0, setpoint: 65.2}
  - {name: medium sandstone, thickness: 0.55, pressure: 72.8e6, strength: 8.0, setpoint: 58.1}
  - {name: fine sandstone, thickness: 1.10, pressure: 114.9e6, strength: 12.0, setpoint: 51.0}
  - {name: sandy mudstone, thickness: 3.67, pressure: 45.2e6, strength: 5.0, setpoint: 63.4}

# Sudden load changes (Fig. 6):
# * jam in the medium sandstone: the bit grabs, +90 N m for 0.3 s -> 236 N m, p_L 8.5 MPa at
#   the setpoint; the fully open valve would still reach 61.7 rad/s > 58.1, so it is
#   recoverable, barely;
# * void in the upper sandy mudstone: the bit breaks into a cavity, -70 N m for 0.4 s ->
#   26.6 N m, p_L 1.3 MPa.
events:
  - {name: jam, start: 9.4, duration: 0.3, torque: 90.0}
  - {name: void, start: 16.0, duration: 0.4, torque: -70.0}

disturbances:
  # Flow disturbance q (m^3/s): 1.5e-5 m^3/s = 0.9 L/min (~0.8 % of the flow) at 0.5 Hz,
  # pump speed and leakage wander.
  flow: {type: sine, amplitude: 1.5e-5, frequency: 0.5}
  # Torque disturbance Delta_r (N m): bit-rock torque fluctuation.
  torque:
    type: sum
    terms:
      - {type: sine, amplitude: 5.0, frequency: 2.5}
      - {type: sine, amplitude: 2.0, frequency: 7.0, phase: 1.0}

drift:
  # Bulk modulus falls 10 % over the run (oil warming, air entrainment): beta * (1 - 0.005 t).
  beta: {type: ramp, start: 0.0, slope: -0.005, initial: 1.0}
