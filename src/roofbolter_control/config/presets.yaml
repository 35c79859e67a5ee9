# Controller parameter presets of roofbolter_control.
#
# 'paper': the values printed in the paper (Section 4), in the paper's units: time scale
# sigma = 1, speed scale S = 1, nominal gain f_nominal = 1, wherever they are stable. Every
# value that is not the printed one is listed by name under 'paper_departures' below (printed
# at start by the controller node and by batch); entries marked "gap" are not given in the
# paper. Reasons and measurements: DEVIATIONS.md.
#
# 'hydraulic' is not written out here: roofbolter_control/presets.py derives it from 'paper'
# with the single rule under 'hydraulic_rule' and the design plant configuration (one rule
# for all nine controllers, no per-controller tuning), then applies 'hydraulic_rule.overrides';
# its departures are 'paper_departures' (less the overridden names) plus
# 'hydraulic_departures'.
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
    k4_form: paper           # Eq. 16 as printed: observer fed f_hat u; 'consistent': k4 f_hat u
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
    lambda_max: 10.0         # bound of lambda01 (deviation; null: automatic, 500 / w01 = 83)
    ineso_bandwidth_max: null  # 1/s, bound of w_base lambda01; null: automatic (1/h = 500)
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
    kd: 112.0                # printed "k_i = 112" for a PD law, read as k_d (stable here)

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
  # values of the paper preset replaced on the hydraulic plant (reasons: hydraulic_departures)
  overrides:
    kd: 6.324555320336759    # 2 sqrt(kp): kd = 112 puts a pole at -112 sigma, past 2/h
    k4_form: consistent      # observer fed k4 f_hat u, consistent with Eq. 45
    lambda_max: null         # automatic: e^3, bandwidth <= e w01 sigma (observers.ineso_bounds)

# One line per parameter of preset 'paper' that is not the printed value (or not printed).
paper_departures:
  k3: "3, Section 4 prints 4: Remark 1 and Theorem 1 need k3 = 3 k1"
  lambda_max: "Eq. 17 capped at lambda01 <= 10 (printed: unbounded, infinite at e2 = 0; the automatic 500 / w01 = 83 collapses at 0.1 % speed noise: MEAE 12.8, 92 % clipped)"
  literal_td: "Han's sgn(y') in Eq. 13 (the printed form runs away on a step up)"
  adaptation_form: "Eq. 44 with the Lyapunov sign, normalised (the printed sign drifts away from the true f)"
  literal_reaching: "|s|^a capped at 20 inside exp (identical below; the printed form overflows)"
  observer_method: "semi-implicit observer step (explicit Euler at h: MEAE 0.72, 79 % clipped on scenario paper)"
  anti_windup: "conditional integration while u is clipped (the paper has no saturation)"
  gaps: "not printed: phi 0.5, neso_delta 0.1, w0_ileso 6, f_hat in [0.2, 5], u and current limits +-20, dead-zone estimates 0"

# One line per departure that preset 'hydraulic' adds to paper_departures.
hydraulic_departures:
  scaling: "time scaled by sigma = 0.5 w_h, speed by S = 0.1 speed_max, input by f_nominal of the design plant (h, h0 unscaled)"
  ineso_error_scale: "Eq. 17's breakpoint |e2| = 1 moved to 0.1 rad/s (S = 7.33 rad/s would keep lambda01 at its cap)"
  lambda_max: "automatic e^3, observer bandwidth <= e w01 sigma = 2200 rad/s, base lowered to 109.6 rad/s so lambda01 ranges over [e, e^3]"
  kd: "2 sqrt(kp) = 6.32 (kd = 112 saturates the valve 100 % of the time)"
  k4_form: "observer fed k4 f_hat u, consistent with Eq. 45 (Eq. 16 feeds f_hat u and leaves (1 - k4) x4_hat uncompensated)"
  limits: "f_min, f_max, u, current and setpoint limits and dead-zone estimates from the design plant file"
