<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>auv_formation</name>
  <version>0.1.0</version>
  <description>Lossy channel, potentials and consensus (paper eq. 40); formation and channel nodes.</description>
  <maintainer email="maintainers@auv-gwo.invalid">AUV GWO maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>auv_common</exec_depend>
  <exec_depend>auv_planner</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
