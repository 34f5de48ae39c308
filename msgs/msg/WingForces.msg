# Per-wing instantaneous aerodynamic forces from the plant (fly_plant), input of the virtual
# torque sensor (fly_torque_sensor), plus the ideal body wrench they produce.

std_msgs/Header header
fly_msgs/WingForce left
fly_msgs/WingForce right
# Ideal (sensor-free) wrench on the body about its centre of mass, body frame [N, N m].
geometry_msgs/Wrench body_wrench
