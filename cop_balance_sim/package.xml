<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cop_balance_sim</name>
  <version>0.1.0</version>
  <description>pybullet and MuJoCo models of the frontal-plane biped of Ito et al. (IFAC 2003), publishing
    joint states and foot-edge load cells and applying effort commands.</description>
  <maintainer email="team@cop-balance.invalid">cop_balance team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cop_balance_msgs_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-pybullet-pip</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
