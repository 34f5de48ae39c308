# State of the virtual (or real) body-torque sensor (fly_torque_sensor), at a low rate.

std_msgs/Header header
# True when a channel hit its range since the last status (the reading was clipped).
bool saturated_yaw
bool saturated_pitch
bool saturated_lift
# Present tare offsets subtracted from the readings [N m, N].
float64 tare_yaw_nm
float64 tare_pitch_nm
float64 tare_lift_n
uint64 samples_published
uint64 saturated_samples
uint64 tare_count
