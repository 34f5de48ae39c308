<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fly_msgs</name>
  <version>0.1.0</version>
  <description>
    Messages of flystand, the simulated tethered torque-sensor test stand of the Harvard
    microrobotic fly: actuator drive commands, state and sample blocks, per-wing aerodynamic
    forces, stroke estimates, torque sensor and controller status, experiment events.
    Build it with colcon to echo and record the custom flystand topics with ROS 2 tools.
  </description>
  <maintainer email="maintainers@example.invalid">flystand maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>
  <depend>std_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
