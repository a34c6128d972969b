<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ftx8_control</name>
  <version>0.1.0</version>
  <description>Wrench observer, fixed and MRAC adaptive admittance, MRAC position control, attitude/rate control and allocation (pure numpy/scipy core) and their nodes</description>
  <maintainer email="ftx8@example.org">ftx8 developers</maintainer>
  <license>Apache-2.0</license>

  <!-- exactly what the modules import (test/unit/test_layers.py checks it) -->
  <exec_depend>ftx8_interfaces_py</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
