cmake_minimum_required(VERSION 3.8)
project(fly_msgs)

# ROS 2 interface package: `colcon build --packages-select fly_msgs` generates the C, C++ and
# Python types from msg/*.msg. (std/ holds copies of standard .msg texts for the Rust crate; it
# is not part of this package.)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ActuatorSamples.msg"
  "msg/ControllerStatus.msg"
  "msg/DriveCommand.msg"
  "msg/DriveState.msg"
  "msg/ExperimentEvent.msg"
  "msg/StandProgress.msg"
  "msg/StrokeEstimate.msg"
  "msg/TorqueSensorStatus.msg"
  "msg/WingForce.msg"
  "msg/WingForces.msg"
  "msg/WingStroke.msg"
  DEPENDENCIES builtin_interfaces geometry_msgs std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
