<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>omni_kinematics</name>
  <version>0.1.0</version>
  <description>Wheel geometry, inverse/forward kinematics, dynamics model and passive-wheel odometry of the 3-wheel omni-directional robot; odometry node.</description>
  <maintainer email="maintainers@omni-soccer.org">omni-soccer maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>omni_runtime</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <!-- from ROS; where missing, built from msgs/tf2_msgs by tools/bootstrap.py -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
