<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>omni_control</name>
  <version>0.1.0</version>
  <description>PID position and PD heading control, goals and trajectories, calibration of the omni-directional robot.</description>
  <maintainer email="maintainers@omni-soccer.org">omni-soccer maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>omni_runtime</exec_depend>
  <exec_depend>omni_kinematics</exec_depend>
  <exec_depend>omni_msgs</exec_depend>
  <!-- omni-calibrate runs on the model bridge -->
  <exec_depend>sim_bridge</exec_depend>
  <exec_depend>motor_board</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- calibration plots only (imported lazily) -->
  <exec_depend>python3-matplotlib</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
