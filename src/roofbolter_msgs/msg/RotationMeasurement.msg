# Measured rotation of the drill motor: what a speed sensor on the machine reports.
# Published by the plant once per control step.

# Stamp: simulated time t_k = k * h in lockstep mode, wall time in real-time mode.
std_msgs/Header header

# Plant session this measurement belongs to (dimensionless): the plant's wall-clock start time
# in ns since the Unix epoch, new every time a plant starts. A controller that sees it change
# resets its observers and integrators (a restarted plant), whatever the step numbers.
uint64 epoch

# Control step index k this measurement belongs to (dimensionless, starts at 0).
uint64 step

# Measured rotation speed y = x2 of the motor shaft, with sensor noise (rad/s).
float64 speed
