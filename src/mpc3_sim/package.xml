<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mpc3_sim</name>
  <version>0.1.0</version>
  <description>PyBullet simulator of the Modular Pipe Climber-III in a pipe network, as a ROS 2 node.</description>
  <maintainer email="mpc3-dev@example.com">mpc3 developers</maintainer>
  <license>Apache-2.0</license>
  <url type="repository">https://github.com/mpc3-dev/mpc3</url>
  <url type="bugtracker">https://github.com/mpc3-dev/mpc3/issues</url>

  <exec_depend>mpc3_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-pybullet-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
