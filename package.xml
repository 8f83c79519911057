<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>omni_humanoid</name>
  <version>0.1.0</version>
  <description>
    Simulation and second-order three-cascade control of a four-mecanum-wheel humanoid
    (Torres-Martinez et al., "Four Wheeled Humanoid Second-Order Cascade Control of
    Holonomic Trajectories"): PyBullet plant, sensor models, fusion observer, the three
    nested control loops as separate nodes, a PID baseline, MCAP recording and analysis.
  </description>
  <maintainer email="omni-humanoid@example.com">omni_humanoid maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- pybullet, mcap, mcap-ros2-support and ruckig have no rosdep keys: install them with
       pip (exact versions in requirements.lock). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
