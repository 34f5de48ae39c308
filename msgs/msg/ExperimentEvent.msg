# A mark in an experiment run (flystand experiment): plan start and end, each point's phases.

uint8 KIND_PLAN_START = 0
uint8 KIND_POINT_START = 1
uint8 KIND_POINT_SETTLED = 2
uint8 KIND_POINT_END = 3
uint8 KIND_PLAN_END = 4
uint8 KIND_ABORTED = 5

std_msgs/Header header
uint8 kind
string plan
string section
uint32 point_index
# The point's actuator inputs and setpoints (NaN where the point does not set one).
float64 power_frequency_hz
float64 power_amplitude_m
float64 power_offset_m
float64 delta2_m
float64 delta3_m
float64 setpoint_yaw_nm
float64 setpoint_pitch_nm
string detail
