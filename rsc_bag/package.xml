<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rsc_bag</name>
  <version>0.1.0</version>
  <description>rosbag2/MCAP bags without rosbag2_py: a crash-safe writer, readers and the recorder node.</description>
  <maintainer email="maintainers@rsc-robotics.org">RSC maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rsc_common</exec_depend>
  <exec_depend>rsc_description</exec_depend>
  <!-- the .msg definitions (read from its share folder) and the types the recorder subscribes to -->
  <exec_depend>rsc_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>mcap</exec_depend>  <!-- pip (no rosdep key) -->
  <exec_depend>mcap-ros2-support</exec_depend>  <!-- pip (no rosdep key) -->
  <exec_depend>rosbags</exec_depend>  <!-- pip (no rosdep key) -->
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
