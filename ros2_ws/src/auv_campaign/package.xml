<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>auv_campaign</name>
  <version>0.1.0</version>
  <description>Monte Carlo campaigns of auv-mission runs (missions x seeds x dropout x comms model x faults) on Dask, with medians, bootstrap intervals and a figure.</description>
  <maintainer email="maintainers@auv-gwo.invalid">AUV GWO maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>auv_common</exec_depend>
  <exec_depend>auv_planner</exec_depend>
  <exec_depend>auv_bringup</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- PyPI only: rosdep pip-key spelling, python3-<pypi-name>-pip (no rosdep index is
       reachable here to confirm them; requirements.txt pins them, setup.py requires them) -->
  <exec_depend>python3-distributed-pip</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
