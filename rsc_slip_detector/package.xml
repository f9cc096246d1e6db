<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rsc_slip_detector</name>
  <version>0.1.0</version>
  <description>Slip detection from PzE features and proprioception: streaming GRU classifier, classical baseline, training, bag replay.</description>
  <maintainer email="maintainers@rsc-robotics.org">RSC maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rsc_msgs</exec_depend>
  <exec_depend>rsc_common</exec_depend>
  <exec_depend>rsc_description</exec_depend>
  <exec_depend>rsc_sensing</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <!-- the GRU (node, training), trial signals, progress bars, report plots, bag replay -->
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- training and evaluation simulate their trials (the node never imports it) -->
  <exec_depend>mcap</exec_depend>  <!-- pip (no rosdep key) -->
  <exec_depend>mcap-ros2-support</exec_depend>  <!-- pip (no rosdep key) -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>diagnostic_msgs</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
