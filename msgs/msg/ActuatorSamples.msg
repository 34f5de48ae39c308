# A block of consecutive actuator drive samples emitted by fly_drive at the drive rate.
# Sample i of the block is at stand time header.stamp + i / sample_rate_hz.
# The plant integrates these; its output is a pure function of this stream.

std_msgs/Header header
# Drive sample rate [Hz] (default 10 kHz).
float64 sample_rate_hz
# Index of the block's first sample since the drive started (gapless across blocks).
uint64 first_index
# drive/command messages the drive handled (accepted + rejected) before this block's first
# sample, and the header stamp of the last of them (zero before the first): a replay of a
# recording applies the recorded commands up to that one before this block.
uint64 commands_received
builtin_interfaces/Time last_command_stamp
# Commands applied within this block, in order: the header stamp of each and the offset of the
# sample it took effect at (lockstep: the first sample at or after stamp + the loop delay).
builtin_interfaces/Time[] applied_command_stamps
uint32[] applied_at
# Power actuator commanded unloaded displacement [m], one per sample.
float64[] delta1_m
# Left control actuator displacement [m], one per sample.
float64[] delta2_m
# Right control actuator displacement [m], one per sample.
float64[] delta3_m
