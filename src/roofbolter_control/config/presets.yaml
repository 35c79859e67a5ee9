# Controller parameter presets of roofbolter_control.
#
# 'paper': the values of the paper (Section 4), in the paper's units: time scale sigma = 1,
# speed scale S = 1, nominal gain f_nominal = 1. Entries marked "gap" are not given in the
# paper; the value and its reason are in DEVIATIONS.md.
#
# 'hydraulic' is not written out here: roofbolter_control/presets.py derives it from 'paper'
# with the single rule under 'hydraulic_rule' and the plant configuration (one rule for all
# nine controllers, no per-controller tuning).
paper:
  common:
    h: 0.002                 # s, integration step (Section 4)
    h0: 0.01                 # s, TD filter factor, h0 > h (Section 4)
    r: 1.0                   # TD speed factor (Section 4); SI r * S * sigma^2 (rad/s^3)
    sigma: 1.0               # 1/s, time scale of the design
    speed_scale: 1.0         # rad/s, speed scale S
    f_nominal: 1.0           # (rad/s^3)/A, nominal gain f0
    f_min: 0.2               # gap: lower projection bound of f_hat
    f_max: 5.0               # gap: upper projection bound of f_hat
    u_min: -20.0             # gap: output limit (A); Tables 3 and 5 peak at 10.3
    u_max: 20.0              # gap: output limit (A)
    i_max: 20.0              # gap: current limit after dead-zone compensation (A)
    delta_l_hat: 0.0         # A, dead-zone estimate (paper model has none numerically)
    delta_r_hat: 0.0         # A
    deadzone_smoothing: 0.0  # A, 0 = the paper's discontinuous inverse (Eq. 7-9)
    setpoint_max: 1.0e+6     # rad/s, setpoint clamp (no clamp in the paper)
    anti_windup: true        # conditional integration while u is clipped (paper: none)
    literal_td: false        # true: Eq. 13 as printed (no sgn(y'))
    observer_method: implicit  # 'euler': the paper's explicit Euler at h
    observer_substeps: 1
  smc:                       # SMC-INESO and its ablations (Eq. 29-45, 49-51)
    tau1: 0.5
    tau2: 0.5
    a: 0.5
    b: 0.3333333333333333    # 1/3
    phi: 0.5                 # gap: 0 < phi < 1 only
    k: 1.0
    k4: 0.8
    k4_form: consistent      # observer fed k4 f_hat u (consistent with Eq. 45); 'paper': f_hat u
    k5: 1.0                  # SMC-INESO-LSS
    reach_exponent_max: 20.0 # bound of |s|^a in exp(|s|^a) (deviation)
    literal_reaching: false  # true: unbounded exp(|s|^a)
    adaptation_form: normalized  # f_hat law: normalized | lyapunov (sign only) | literal
  ineso:                     # Eq. 16-17
    w01: 6.0
    k1: 1.0
    k2: 2.0
    k3: 3.0                  # Remark 1 / Theorem 1: 3 k1 (Section 4 prints 4; deviation)
    alpha1: -0.75
    alpha2: 0.5
    lambda_max: null         # null: automatic bound (observers.ineso_bounds): 83 here
    ineso_bandwidth_max: null  # rad/s, null: automatic (observers.ineso_bounds): 1/h = 500
    ineso_error_scale: 1.0   # breakpoint |e2| = 1 of Eq. 17, in units of S (paper: 1)
    literal_ineso: false     # true: unbounded Eq. 17 (raises instead of NaN)
  leso:                      # SMC-INESO-LESO, ADRC, ASMC differentiator
    beta01: 100.0
    beta02: 600.0
    beta03: 1000.0
  neso:                      # SMC-INESO-NESO
    neso_alpha1: 1.0
    neso_alpha2: 0.75
    neso_alpha3: 0.5
    neso_delta: 0.1          # gap: 0 < delta < 1 only
  ileso:                     # PD-ILESO observer (form documented in observers.py)
    w0_ileso: 6.0            # gap: the paper's observer bandwidth w01
  asmc:                      # Eq. 52-55
    tau21: 0.5
    tau22: 0.5
    a21: 0.6
    b21: 0.8
    k21: 1.0
  adrc:                      # Eq. 56-57
    k31: 6.0
    k32: 8.0
  pd_ileso:                  # Eq. 58-59
    kp: 10.0
    kd: 6.324555320336759    # printed "k_i = 112" for a PD law; settled 2 sqrt(kp)

hydraulic_rule:
  # sigma = sigma_fraction * w_h, w_h = sqrt(4 beta D_m^2 / (V_r J_t)) of the plant:
  # 0.5 puts the LESO's slow poles (3.1 sigma) above w_h and ADRC's fast pole (7.1 sigma)
  # inside the discrete limit 2/h (measured sweep 0.1-1.0 in DEVIATIONS.md)
  sigma_fraction: 0.5
  # S = speed_scale_fraction * speed_max (rad/s): normalised setpoints of order 10
  # (measured sweep S = 1, 3, 7.33, 20, 73 rad/s in DEVIATIONS.md)
  speed_scale_fraction: 0.1
  # INESO breakpoint |e2| of Eq. 17 (rad/s; the controller parameter ineso_error_scale is this
  # divided by S): about twice the speed sensor's noise std (0.05 rad/s), the size of the
  # observer's a-priori errors (median 0.12 rad/s); with S = 7.33 rad/s the normalised error
  # is 1e-3..0.05 and lambda_01 sits at its cap at every step (sweep in DEVIATIONS.md)
  ineso_error_scale: 0.1
  # f_nominal, f_min, f_max, i_max, delta_l, delta_r, speed_max come from the plant;
  # u_max = min(i_max - delta_r, x_vmax / k_v), u_min = max(i_min - delta_l, -x_vmax / k_v)
