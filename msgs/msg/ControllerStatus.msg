# Status of the torque controller (fly_controller), once per control update.

uint8 MODE_CLOSED_LOOP = 0
uint8 MODE_OPEN_LOOP = 1
uint8 MODE_FEEDFORWARD_ONLY = 2

std_msgs/Header header
uint8 mode
# Setpoint and cycle-averaged measurement, body frame [N m]: yaw about z, pitch about y.
float64 setpoint_yaw_nm
float64 setpoint_pitch_nm
float64 measured_yaw_nm
float64 measured_pitch_nm
# Feedforward and feedback parts of the actuator commands [m].
float64 feedforward_delta2_m
float64 feedforward_delta3_m
float64 feedforward_offset_m
float64 feedback_delta2_m
float64 feedback_delta3_m
float64 feedback_offset_m
# Commands sent to the drive [m].
float64 command_delta2_m
float64 command_delta3_m
float64 command_offset_m
# Integrator states [N m s] and whether anti-windup is holding them.
float64 integral_yaw
float64 integral_pitch
bool saturated_yaw
bool saturated_pitch
# When the current torque setpoint arrived (the controller's clock), and whether the feedback
# still waits out the loop delay after it (until a stroke ran under a command sent after it).
builtin_interfaces/Time setpoint_received
bool feedback_held
# Rejected setpoints since start (NaN, inf, out of range).
uint64 setpoints_rejected
# Where the feedforward torque map came from (model, or a file path).
string torque_map_source
