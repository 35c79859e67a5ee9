# Internal signals of the speed controller at step k, for analysis and tuning.
# A term a controller does not have is NaN (e.g. s for ADRC, f_hat for PD-ILESO); a term it
# has is always finite (observer_gain is 0 before the observer's first step after a restart).

std_msgs/Header header

# Control step index k this state belongs to (dimensionless).
uint64 step

# Controller algorithm name, e.g. 'smc_ineso'.
string algorithm

# Speed setpoint x_d (rad/s).
float64 x_d

# Transition process output x_d1, the tracked reference (rad/s), Eq. 12.
float64 x_d1

# Transition process derivative x_d2 = dx_d1/dt (rad/s^2), Eq. 12.
float64 x_d2

# Transition process acceleration u1 = d^2x_d1/dt^2, the feed-forward (rad/s^3), Eq. 13.
float64 x_d1_ddot

# Measurement y used in this step (rad/s).
float64 y

# Tracking error e = x_d1 - x2_hat or x_d1 - y (rad/s), Eq. 29.
float64 e

# Tracking error derivative de/dt = x_d2 - x3_hat (rad/s^2).
float64 e_dot

# Tracking error integral (rad).
float64 e_int

# Sliding variable s (rad/s), Eq. 29 or Eq. 49.
float64 s

# Observer estimate of speed x2 (rad/s).
float64 x2_hat

# Observer estimate of acceleration x3 (rad/s^2).
float64 x3_hat

# Observer estimate of the extended state x4, the total disturbance (rad/s^3).
float64 x4_hat

# Input term b u the observer was fed over this step (rad/s^3): k4 f_hat u (or f_hat u) of the
# previous step for the SMC family, b0 u for ADRC and PD-ILESO; NaN without an extended state.
# x4_hat estimates PlantTruth.jerk - observer_input (its own model's x4), which differs from
# PlantTruth.total_disturbance by (f x_v / k_v - observer_input).
float64 observer_input

# Observer gain factor lambda_01 (Eq. 17) or fal slope used this step (dimensionless).
float64 observer_gain

# Adaptive estimate e4_hat of the observer error x4_hat - x4 (rad/s^3), Eq. 43.
float64 e4_hat

# Adaptive estimate f_hat of the gain f ((rad/s^3)/A), Eq. 44.
float64 f_hat

# Sliding-mode control law u0 (rad/s^3), Eq. 42.
float64 u0

# Control input u before dead-zone compensation (A), Eq. 45, after output limits.
float64 u

# Valve current commanded after dead-zone compensation (A), Eq. 7-9.
float64 current

# True if the output limit clipped u this step (anti-windup active).
bool saturated

# Wall time the controller update took (s).
float64 compute_time

# Health of the controller, a level of diagnostic_msgs/DiagnosticStatus (dimensionless):
# 0 OK, 1 WARN (u saturated in over half of the last 1 s, or the averaged tracking error
# beyond the speed scale), 2 ERROR (a loss of control or a failed step within the last 1 s,
# or the plant's period differs from h).
uint8 health

# Steps the controller could not complete or abandoned since it was configured (count): a
# failed step or a loss of control; each reset the core and held the last current.
uint32 diverged

# Losses of control detected since it was configured (count): sustained saturation with a
# growing error, a tracking error that stays large, or an observer state or gain not finite or
# beyond its bound (see roofbolter_control.health); each is also counted in diverged.
uint32 lost_control
