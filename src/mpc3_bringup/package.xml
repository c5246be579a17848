<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mpc3_bringup</name>
  <version>0.1.0</version>
  <description>Scenario runner, sweep and launch files of the mpc3 suite (the MPC-III in ROS 2).</description>
  <maintainer email="mpc3-dev@example.com">mpc3 developers</maintainer>
  <license>Apache-2.0</license>
  <url type="repository">https://github.com/mpc3-dev/mpc3</url>
  <url type="bugtracker">https://github.com/mpc3-dev/mpc3/issues</url>

  <exec_depend>mpc3_common</exec_depend>
  <exec_depend>mpc3_sim</exec_depend>
  <exec_depend>mpc3_differential</exec_depend>
  <exec_depend>mpc3_monitor</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-psutil</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
