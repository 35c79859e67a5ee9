# Life cycle and health of the plant node, published on every change and at 1 Hz of its clock.

uint8 STATE_WAITING = 0   # waiting for the controller (and recorder) before stepping
uint8 STATE_RUNNING = 1   # stepping the scenario
uint8 STATE_FINISHED = 2  # scenario ended; no more measurements follow

std_msgs/Header header

# One of the STATE_* constants.
uint8 state

# Simulation mode: 'lockstep' (advances on each command, publishes /clock) or 'realtime'.
string mode

# Plant session (dimensionless): wall-clock start time of this plant in ns since the Unix
# epoch, as in RotationMeasurement.epoch.
uint64 epoch

# Last completed control step index k (dimensionless).
uint64 step

# Number of steps of the whole scenario (dimensionless).
uint64 total_steps

# Control period h (s).
float64 period

# Commands admitted although they answer a step before the current one (real-time mode; they
# are applied, zero-order hold), count of messages.
uint64 late_commands

# Steps integrated without a command answering them (real-time mode: zero-order hold used, or
# the valve safe), count of steps.
uint64 missing_commands

# Commands whose current was NaN or inf (the valve goes to its safe position), count of
# messages.
uint64 rejected_commands

# Commands whose current was outside [i_min, i_max] and was saturated, count of messages.
uint64 saturated_commands

# Commands not applied because they answer no current step: another epoch (plant session),
# in lockstep another step than the current one, in real time a step outside the last
# command_timeout_periods steps or older than the command held, count of messages.
uint64 stale_commands

# Times the command timeout closed the valve (real-time mode), count.
uint64 timeouts

# Longest run of consecutive steps integrated without a command answering them (real-time
# mode), count of steps; times period it is the longest gap without a fresh command (s).
uint64 longest_missing_run
