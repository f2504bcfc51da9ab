<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>omni_kicker</name>
  <version>0.1.0</version>
  <description>The three-head kicker (heads at 0/120/240 deg).</description>
  <maintainer email="maintainers@omni-soccer.org">omni-soccer maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- still empty: dependencies implied by its role (kick requests in, kicker commands out) -->
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>omni_kinematics</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>omni_runtime</exec_depend>
  <exec_depend>omni_msgs</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
