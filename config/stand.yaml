# flystand: the stand's ROS 2 parameters (filled in as the nodes land).
/**:
  ros__parameters:
    use_sim_time: false
