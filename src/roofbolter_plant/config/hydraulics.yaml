# Hydraulic rotation system of a roofbolter: parameters of Eq. 1-6 and Eq. 11 of the paper
# (smc-ineso-roofbolter.md, Section 2).  Every value is SI; the comment gives the unit, the
# value in workshop units where that helps, and where it comes from.  Loaded and validated by
# roofbolter_plant.hydraulics.load_params (unknown or missing keys are errors).
#
# The paper gives no numbers for the plant, so these are a physically plausible machine:
# a fixed pump of 117 L/min (31 gpm, the high-volume section of a Fletcher bolter; Coal Age,
# "Optimizing drilling parameters for improved bolting safety and performance") with its
# relief valve, a proportional valve and a 180 cm^3/rev rotation motor at the chuck.
# Textbook values follow H. E. Merritt, "Hydraulic Control Systems", Wiley 1967 (orifice
# flow, bulk modulus, valve-controlled motor).  Derived numbers below were computed with
# roofbolter_plant.hydraulics (w_h = sqrt(4 beta D_m^2 / (V_r J_t)), gain_factor, gain_bounds,
# steady_state).
#
# Resulting machine (the numbers are checked in test/test_hydraulics.py):
#   hydraulic natural frequency w_h = sqrt(4 beta D_m^2 / (V_r J_t)) = 270 rad/s (43 Hz)
#   stall torque D_m P_s = 387 N m;  full-open valve at p_L = 8 MPa passes 115 L/min (~ pump)
#   steady drilling (scenarios/default.yaml, Table 1): p_L 2.5 (coal) .. 7.8 MPa (fine
#   sandstone, 58 % of P_s) at 640 .. 487 rpm, current 0.75 .. 0.80 A.

# --- motor and load, Eq. 1-2 --------------------------------------------------------------
# Motor displacement (m^3/rad): 180 cm^3/rev * 1e-6 / (2 pi).  Roofbolter rotation motors are
# 180-240 cm^3/rev; 180 makes 117 L/min give 650 rpm, just above the fastest setpoint
# (640 rpm), so every setpoint fits within the pump flow.
D_m: 2.8647889756541162e-5
# Motor leakage coefficient (m^3/(s Pa)): 6e-12 leaks 3.6 L/min at 10 MPa, ~3 % of the
# pump flow (volumetric efficiency ~97 % of a gear/gerotor motor; assumed).
C_tm: 6.0e-12
# Oil volume of both motor chambers plus the hoses to the valve (m^3): 1.2 L
# (2 x 2 m of 3/4" hose = 1.14 L, plus the motor; assumed).
V_r: 1.2e-3
# Effective bulk modulus (Pa): 0.8 GPa, low end of 0.7-1.4 GPa for mineral oil because the
# hoses and entrained air soften it (Merritt).
beta: 8.0e8
# Total inertia at the motor shaft (kg m^2): motor rotor, gear case / chuck and drill steel
# (rotor ~5e-3, chuck ~1.5e-2, steel and bit ~1e-3, reflected; assumed).
J_t: 0.03
# Total viscous damping (N m s/rad): 0.15 -> 10 N m at 640 rpm (bearings, flushing; assumed).
B_t: 0.15
# Total angular stiffness (N m/rad): 0.  The paper's G_t theta term models a spring; a
# continuously rotating drill shaft has none (deviation from the paper, configurable).
G_t: 0.0
# Constant modelling-error torque Delta_r of Eq. 2 (N m); time-varying parts come from the
# scenario's disturbances.torque.
Delta_r: 0.0
# Speed scale of the resistive load (rad/s): the rock torque T_t acts as T_t tanh(omega/eps),
# so it opposes rotation and cannot drive the bit backwards at standstill.  2 rad/s = 19 rpm,
# well below drilling speeds, where tanh = 1 and Eq. 2 holds exactly.  0 = Eq. 2 literally.
load_speed_epsilon: 2.0

# --- valve, Eq. 3-6 -----------------------------------------------------------------------
# Discharge coefficient (dimensionless): 0.61, sharp-edged orifice (Merritt).
C_d: 0.61
# Area gradient of the spool (m): 18 mm, metering notches on ~60 % of a 10 mm spool's
# circumference.  Sized so the full opening C_d W x_vmax = 2.42e-5 m^2 passes about the pump
# flow (115 L/min) at p_L = 8 MPa, the load pressure of the hard strata; softer strata run
# at lower p_L and get more flow, so all setpoints 51-67 rad/s are reachable with load
# (fine sandstone: full opening would reach 66 rad/s against its 51 rad/s setpoint).
W: 0.018
# Oil density (kg/m^3): ISO VG 46 mineral oil at ~40 C.
rho: 870.0
# Supply pressure (Pa) = relief setting, constant (fixed pump + relief valve): 135 bar, within
# the 131-138 bar of roofbolter rotation circuits.  Also the cross-port relief: p_L is kept
# in [-P_s, P_s].
P_s: 1.35e7
# Spool gain (m/A): k_v (i_max - delta_r) = 2.5e-3 * 0.88 = 2.2e-3 = x_vmax, so Eq. 5 is
# continuous at i_max.  On the negative side x_v reaches -x_vmax at i = -0.98 A and is held.
k_v: 2.5e-3
# Maximum spool displacement (m): 2.2 mm (proportional valves: +-1..3 mm).
x_vmax: 2.2e-3
# Current range of the valve driver (A): +-1 A; commands beyond are saturated.
i_max: 1.0
i_min: -1.0
# Dead-zone boundaries of Eq. 6 (A): overlapped spool, ~10-12 % of the command range;
# deliberately asymmetric (unknown to the controller, estimated by its dead-zone law).
delta_l: -0.10
delta_r: 0.12
# Spool time constant (s), optional, in [0, 10]: 0 (default) is the static valve of Eq. 5-6,
# the spool at the applied current's position at once (the paper's model).  tau > 0 puts a
# first-order lag between the applied current and the spool: its stroke s (the current that
# would hold it, A) follows ds/dt = (i - s) / tau, solved exactly within each step, and the
# dead zone (the spool's overlap) and saturation act on the moving spool, x_v =
# spool_position(s).  Proportional valves: ~3-20 ms.  Resolve it: tau far below the RK4
# sub-step (0.2 ms here) acts as a lag of a fraction of a sub-step (an O(h / substeps)
# error, measured in test_hydraulics.py).  The plant's input delay (s) is the scenario's
# key input_delay (the rig's: driver, bus, network), not this file's.
valve_time_constant: 0.0
# Second-order valve instead (optional): natural frequency (rad/s, in [0, 1e5]; 0 = none, the
# default) and damping ratio (dimensionless, in (0, 100], default 1) of
# s'' + 2 zeta w s' + w^2 s = w^2 i, solved exactly within each step (the stroke and its
# rate are plant states).  Proportional valves: 2 pi (20..100 Hz), zeta 0.5..1.  At most one
# of valve_time_constant and valve_natural_frequency may be > 0.  Set it in a plant file or a
# scenario's hydraulics_overrides (no command-line flag).
valve_natural_frequency: 0.0
valve_damping: 1.0

# --- simulation ---------------------------------------------------------------------------
# RK4 sub-steps per control period (count): at h = 2 ms the sub-step is 0.2 ms and
# w_h * h / substeps = 270 * 2e-4 = 0.054 << 1.  The stiffest other mode is the resistive
# load at standstill, T / (eps J_t) = 390 / (2 * 0.03) = 6.5e3 1/s -> 1.3 per sub-step,
# inside RK4's stability limit of 2.78.
substeps: 10
# Top of the speed range (rad/s): 700 rpm; roofbolters keep rotation below it.  Setpoints
# must not exceed it.
speed_max: 73.3

# --- gain f(t) of Eq. 11, for the controllers ---------------------------------------------
# f = 4 beta C_d W k_v D_m / (V_r J_t sqrt(rho)) * sqrt(P_s - sgn(x_v) p_L)
#   = 2370 (rad/s^3)/(A sqrt(Pa)) * sqrt(P_s - sgn(x_v) p_L)
# Nominal at p_nominal = 4 MPa (the thickness-weighted mean steady load pressure of Table 1's
# strata is 3.9 MPa): f = 2370 * sqrt(9.5e6) = 7.30e6 (rad/s^3)/A.
p_nominal: 4.0e6
f_nominal: 7.30e6
# Range for forward flow over p_L in [0, 0.85 P_s] with beta and k_v each +-20 %:
#   f_min = 0.8^2 * 2370 * sqrt(0.15 P_s) = 2.158e6 -> 2.15e6 (rounded down),
#   f_max = 1.2^2 * 2370 * sqrt(P_s) = 1.254e7 -> 1.26e7 (rounded up).
# (Braking with the spool reversed sees sqrt(P_s + p_L), up to 1.77e7 at the same +-20 %.)
f_min: 2.15e6
f_max: 1.26e7
