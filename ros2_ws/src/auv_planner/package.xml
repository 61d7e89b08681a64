<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>auv_planner</name>
  <version>0.1.0</version>
  <description>Scenario contract, path cost (eqs. 33-38), GWO and GA planners, planner node.</description>
  <maintainer email="maintainers@auv-gwo.invalid">AUV GWO maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>auv_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- PyPI only: rosdep pip-key spelling, python3-<pypi-name>-pip (no rosdep index is
       reachable here to confirm them; requirements.txt pins them, setup.py requires them) -->
  <exec_depend>python3-threadpoolctl-pip</exec_depend>
  <!-- the optimizers extra (setup.py): nevergrad:NAME, imported only when named -->
  <exec_depend>python3-nevergrad-pip</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
