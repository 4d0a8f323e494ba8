<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cop_balance_controller</name>
  <version>0.1.0</version>
  <description>CoP feedback balance controller of Ito et al. (IFAC 2003) for the biped double
    support phase (and the upright posture control of its section 2): numpy core, plant models,
    the controller and trajectory nodes. What a robot deployment needs and nothing more.</description>
  <maintainer email="team@cop-balance.invalid">cop_balance team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cop_balance_msgs_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
