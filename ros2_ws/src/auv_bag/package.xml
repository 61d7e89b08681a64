<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>auv_bag</name>
  <version>0.1.0</version>
  <description>rosbag2 (MCAP) recording for any ROS 2 graph: record, replay, info, recover, convert; a flushing MCAP writer built on rosbags and mcap; a live view for the Foxglove app (Foxglove SDK).</description>
  <maintainer email="maintainers@auv-gwo.invalid">AUV GWO maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>auv_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- PyPI only: rosdep pip-key spelling, python3-<pypi-name>-pip (no rosdep index is
       reachable here to confirm them; requirements.txt pins them, setup.py requires them) -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-zstandard-pip</exec_depend>
  <exec_depend>python3-backports-zstd-pip</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-numpy</test_depend>
  <test_depend>nav_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
