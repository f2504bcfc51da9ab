<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>world_model</name>
  <version>0.1.0</version>
  <description>Team world-model constructor.</description>
  <maintainer email="maintainers@omni-soccer.org">omni-soccer maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- still empty: dependencies implied by its role (local worlds in, team world model out) -->
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>omni_localization</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-filterpy-pip</exec_depend>
  <exec_depend>omni_runtime</exec_depend>
  <exec_depend>omni_msgs</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
