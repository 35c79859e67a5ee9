# Rotation speed setpoint x_d, as set according to the rock being drilled (Table 1 of the paper).

std_msgs/Header header

# First control step index k at which this setpoint applies (dimensionless); 0 = at once.
# In lockstep mode the plant publishes each scheduled change ahead of its step, so that every
# run applies it at exactly the same step.
uint64 step

# Desired rotation speed x_d (rad/s).
float64 speed

# Who set it: 'scenario' for the plant's schedule, anything else for a user override.
string source

# Plant session that put this setpoint in force (RotationMeasurement.epoch, dimensionless): set
# by the plant on active_setpoint, so a controller follows only its own plant's setpoints when
# two plants share a namespace. 0 (a request on setpoint, or any other publisher): no session,
# applied by every controller.
uint64 epoch
