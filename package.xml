<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>coopdiff_ros</name>
  <version>0.1.0</version>
  <description>Anticipation of 3D human-object interaction (CoopDiff): the anticipator node, bag replay and tools.</description>
  <maintainer email="coopdiff@example.com">coopdiff-ros developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>coopdiff_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>shape_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <!-- Python libraries (torch, numpy, scipy, trimesh, rosbags, mcap, safetensors, roma) come from pip:
       pip install -e . (see README) -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
