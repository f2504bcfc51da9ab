<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>role_engine</name>
  <version>0.1.0</version>
  <description>Role Engine and Behaviour layer: roles turned into behaviours and trajectories.</description>
  <maintainer email="maintainers@omni-soccer.org">omni-soccer maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- still empty: dependencies implied by its role (roles in, motion goals and kicks out) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>omni_control</exec_depend>
  <exec_depend>omni_kicker</exec_depend>
  <exec_depend>omni_runtime</exec_depend>
  <exec_depend>omni_kinematics</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>omni_msgs</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
