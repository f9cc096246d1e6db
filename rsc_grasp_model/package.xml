<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rsc_grasp_model</name>
  <version>0.1.0</version>
  <description>Contact-centric grasp model: grasp matrix G, hand Jacobian J (Pinocchio), internal-force null space, graspability and controllability.</description>
  <maintainer email="maintainers@rsc-robotics.org">RSC maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rsc_msgs</exec_depend>
  <exec_depend>rsc_common</exec_depend>
  <exec_depend>rsc_description</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
