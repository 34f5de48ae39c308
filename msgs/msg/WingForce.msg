# Instantaneous quasi-steady aerodynamic force of one wing (eqs. 12-16 of the paper),
# in the body frame (REP-103 body axes: x toward the head, y left, z dorsal; see docs/model.md).

# Stroke angle [rad] and rate [rad/s] of the wing.
float64 stroke_rad
float64 stroke_rate_rad_s
# Passive angle of attack, eq. (11) [rad].
float64 angle_of_attack_rad
# Lift [N] (along body x) and drag [N] (opposing the stroke, in the stroke plane).
float64 lift_n
float64 drag_n
# Total aerodynamic force on the wing in the body frame [N].
geometry_msgs/Vector3 force_n
# Point where it acts (centre of pressure) in the body frame [m].
geometry_msgs/Point center_of_pressure_m
