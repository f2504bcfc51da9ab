<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>omni_bringup</name>
  <version>0.1.0</version>
  <description>Bringup of omni-soccer: launcher (omni-launch), omni-node, match runner, configs.</description>
  <maintainer email="maintainers@omni-soccer.org">omni-soccer maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>omni_kicker</exec_depend>
  <exec_depend>world_model</exec_depend>
  <exec_depend>team_link</exec_depend>
  <exec_depend>ai_core</exec_depend>
  <exec_depend>role_engine</exec_depend>
  <exec_depend>omni_localization</exec_depend>
  <exec_depend>omni_vision</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>omni_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>omni_control</exec_depend>
  <exec_depend>omni_runtime</exec_depend>
  <!-- node classes loaded at run time by the registry -->
  <exec_depend>omni_kinematics</exec_depend>
  <exec_depend>sim_bridge</exec_depend>
  <exec_depend>motor_board</exec_depend>
  <exec_depend>omni_camera</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- omni-match: statistics, report; foxglove-sdk has no rosdep key yet -->
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- recorder and omni-replay (mcap, mcap_ros2 have no rosdep key: pip) -->
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
