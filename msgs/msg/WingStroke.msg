# Stroke statistics of one wing over one stroke cycle (what the paper's video script extracted).

# Maximum, minimum, mean and total (max - min) stroke angle [rad].
float64 max_rad
float64 min_rad
float64 mean_rad
float64 total_rad
# Phase of the stroke relative to the power drive at the cycle start [rad].
float64 phase_rad
