# State of the actuator drive (fly_drive), published at a low rate and on every change.

uint8 STATE_IDLE = 0
uint8 STATE_RUNNING = 1
uint8 STATE_SAFE = 2

std_msgs/Header header
# One of STATE_*. SAFE: the watchdog tripped; left only on a new explicit command.
uint8 state
# Seconds since the last accepted command [s].
float64 command_age_s
# Present (ramped) values actually driven.
float64 power_frequency_hz
float64 power_amplitude_m
float64 power_offset_m
float64 delta2_m
float64 delta3_m
# Targets the ramps are moving toward (after clamping to the limits).
float64 target_power_frequency_hz
float64 target_power_amplitude_m
float64 target_power_offset_m
float64 target_delta2_m
float64 target_delta3_m
# True when the last command asked for more than the limits allow and was clamped.
bool limited
# Counters since start.
uint64 commands_accepted
uint64 commands_rejected
uint64 samples_emitted
