<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sim_bridge</name>
  <version>0.1.0</version>
  <description>pybullet simulation bridge: world, omni-camera, kicker, clock, referee.</description>
  <maintainer email="maintainers@omni-soccer.org">omni-soccer maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>omni_vision</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>omni_runtime</exec_depend>
  <exec_depend>omni_kinematics</exec_depend>
  <exec_depend>omni_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- omni-camera images (implied by its role) -->
  <exec_depend>python3-opencv</exec_depend>
  <!-- physics (implied by its role); pip rosdep key (no Debian/Ubuntu package) -->
  <exec_depend>python3-pybullet-pip</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
