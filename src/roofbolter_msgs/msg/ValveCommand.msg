# Command to the proportional valve of the rotation circuit.

# Stamp of the measurement this command answers (copied from RotationMeasurement.header).
std_msgs/Header header

# Plant session of the measurement this command answers (copied from
# RotationMeasurement.epoch, dimensionless). The plant ignores, and counts as stale, a command
# for another session.
uint64 epoch

# Control step index k of the measurement this command answers (dimensionless).
# In lockstep mode the plant integrates [t_k, t_k + h] with this command.
uint64 step

# Valve coil current i (A). Positive drives the motor in the drilling direction.
# The plant saturates it to [-i_max, i_max]; a NaN or inf value is rejected and the valve
# goes to its safe (closed, no flow) position.
float64 current
