<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rsc_bringup</name>
  <version>0.1.0</version>
  <description>Graph configurations, the graph runner and the rsc command line.</description>
  <maintainer email="maintainers@rsc-robotics.org">RSC maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rsc_msgs</exec_depend>
  <exec_depend>rsc_common</exec_depend>
  <exec_depend>rsc_sensing</exec_depend>
  <exec_depend>rsc_slip_detector</exec_depend>
  <exec_depend>rsc_grasp_model</exec_depend>
  <exec_depend>rsc_controller</exec_depend>
  <exec_depend>rsc_sim_bridge</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rsc_description</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>domain_coordinator</exec_depend>
  <!-- the launch files (ros2 launch); not in the pip wheels used here, see the README -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>mcap</exec_depend>  <!-- pip (no rosdep key) -->
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>rsc_bag</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>std_msgs</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
