# A command to the actuator drive (fly_drive). Only the fields named in `fields` are applied;
# the drive ramps or slews to them and clamps them to its limits whatever is asked.
# Sent by fly_controller (closed loop or open-loop forwarding) or by an operator.

uint8 SET_FREQUENCY = 1
uint8 SET_AMPLITUDE = 2
uint8 SET_OFFSET = 4
uint8 SET_DELTA2 = 8
uint8 SET_DELTA3 = 16
uint8 SET_ALL = 31

std_msgs/Header header
# Bitmask of SET_* flags: which of the fields below this command sets.
uint8 fields
# Power actuator drive frequency [Hz].
float64 power_frequency_hz
# Power actuator drive amplitude, as unloaded tip displacement [m] (paper: +-300 um).
float64 power_amplitude_m
# Power actuator DC offset, as unloaded tip displacement [m] (pitch torque).
float64 power_offset_m
# Left control actuator (left wing pivot) displacement, positive outward [m].
float64 delta2_m
# Right control actuator (right wing pivot) displacement, positive outward [m].
float64 delta3_m
