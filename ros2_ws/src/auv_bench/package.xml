<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>auv_bench</name>
  <version>0.2.0</version>
  <description>Benchmarks that print the figures of merit (planner, tracking, formation, mission, soak) and the peers harness.</description>
  <maintainer email="maintainers@auv-gwo.invalid">AUV GWO maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>auv_common</exec_depend>
  <exec_depend>auv_planner</exec_depend>
  <exec_depend>auv_sim</exec_depend>
  <exec_depend>auv_control</exec_depend>
  <exec_depend>auv_formation</exec_depend>
  <exec_depend>auv_bag</exec_depend>
  <exec_depend>auv_bringup</exec_depend>
  <exec_depend>auv_campaign</exec_depend>
  <exec_depend>auv_viz</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- PyPI only: rosdep pip-key spelling, python3-<pypi-name>-pip (no rosdep index is
       reachable here to confirm them; requirements.txt pins them, setup.py requires them) -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-websockets-pip</exec_depend>
  <!-- `auv-bench peers` only (setup.py extra "peers", `make bench-peers`) -->
  <exec_depend>python3-mealpy-pip</exec_depend>
  <exec_depend>python3-pygad-pip</exec_depend>
  <exec_depend>python3-ompl-pip</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
