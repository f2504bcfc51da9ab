<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>omni_localization</name>
  <version>0.1.0</version>
  <description>Self-localization from arcs and flags (sensitivity map, flags with hysteresis) fused with odometry.</description>
  <maintainer email="maintainers@omni-soccer.org">omni-soccer maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- still empty: dependencies implied by its role (observations and odometry in, pose out) -->
  <exec_depend>omni_kinematics</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>omni_runtime</exec_depend>
  <exec_depend>omni_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
