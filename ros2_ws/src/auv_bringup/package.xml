<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>auv_bringup</name>
  <version>0.1.0</version>
  <description>Missions, the mission launcher with its monitor, the in-process twin and the demo.</description>
  <maintainer email="maintainers@auv-gwo.invalid">AUV GWO maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>auv_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>auv_planner</exec_depend>
  <exec_depend>auv_sim</exec_depend>
  <exec_depend>auv_control</exec_depend>
  <exec_depend>auv_nav</exec_depend>
  <exec_depend>auv_bag</exec_depend>
  <exec_depend>auv_formation</exec_depend>
  <exec_depend>auv_viz</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
