# One stroke cycle as estimated online by fly_estimator from /fly/wing_angle and /fly/body_torque.

std_msgs/Header header
# Cycle counter since start; stamp is the cycle's end.
uint64 cycle
# Start time of the cycle (stand time).
builtin_interfaces/Time cycle_start
# Flapping frequency from the cycle's period [Hz].
float64 frequency_hz
fly_msgs/WingStroke left
fly_msgs/WingStroke right
# Cycle-averaged lift along body x [N] and body torques [N m] (yaw about z, pitch about y).
float64 lift_n
float64 torque_yaw_nm
float64 torque_pitch_nm
# Wing-angle samples used, and samples the cycle should have had but did not get.
uint32 samples_used
uint32 samples_missing
# False when the cycle was too incomplete or noisy to trust (then values are the best effort).
bool valid
# The drive/command messages the drive had handled when this cycle started, and the header stamp
# of the last of them (from drive/samples; both zero when the estimator is not fed the drive
# stream): the cycle ran under that command. The controller waits for it after a setpoint step.
uint64 commands_before_start
builtin_interfaces/Time last_command_stamp
